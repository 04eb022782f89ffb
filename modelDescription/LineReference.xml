<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="LineReference" guid="{fd484f5b-6eed-5b71-b26c-df0c51babafc}" description="Reference posture moving along a line (or a circle) and then stopping, Section 5" author="diffdrive-fmu contributors" version="0.1.0" copyright="Copyright (c) 2026 diffdrive-fmu contributors" license="MIT OR Apache-2.0" generationTool="diffdrive-fmu 0.1.0" generationDateAndTime="2026-12-13T00:00:00Z" variableNamingConvention="flat" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="LineReference" needsExecutionTool="false" completedIntegratorStepNotNeeded="true" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <CoSimulation modelIdentifier="LineReference" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="m">
      <BaseUnit m="1"/>
      <DisplayUnit name="mm" factor="1000"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
      <DisplayUnit name="ms" factor="1000"/>
    </Unit>
    <Unit name="rad">
      <BaseUnit rad="1"/>
      <DisplayUnit name="deg" factor="57.29577951308232"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit s="-1" rad="1"/>
      <DisplayUnit name="rpm" factor="9.549296585513721"/>
      <DisplayUnit name="deg/s" factor="57.29577951308232"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Events: initialization, parameter changes, sampling notes"/>
    <Category name="logStatusWarning" description="Messages of calls that return fmi2Warning"/>
    <Category name="logStatusDiscard" description="Messages of calls that return fmi2Discard (always logged)"/>
    <Category name="logStatusError" description="Messages of calls that return fmi2Error (always logged)"/>
    <Category name="logStatusFatal" description="Messages of calls that return fmi2Fatal (always logged)"/>
    <Category name="logFmiCalls" description="Every call into the FMU with its arguments"/>
    <Category name="logAll" description="All of the above"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" tolerance="0.000001" stepSize="0.01"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="x_ref" valueReference="10" description="Reference position x, eq. (27)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="y_ref" valueReference="11" description="Reference position y, eq. (27)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="phi_ref" valueReference="12" description="Reference heading, eq. (29)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="shape" valueReference="100" description="1: line (Section 5), 2: circle" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="x_start" valueReference="101" description="Start point x (Section 5: 0)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="m"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="y_start" valueReference="102" description="Start point y (Section 5: 0)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="m"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="heading" valueReference="103" description="Heading at the start, kept on the line (Section 5: pi/4)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.7853981633974483" unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="speed" valueReference="104" description="Speed along the line (Section 5: 0.5 m/s)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.5" unit="m/s"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="duration" valueReference="105" description="Time it moves before it stops (Section 5: 3 s)" causality="parameter" variability="fixed" initial="exact">
      <Real start="3" unit="s" min="0"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="radius" valueReference="106" description="Circle radius (shape 2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.5" unit="m" min="0"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="angular_speed" valueReference="107" description="Turn rate on the circle, positive to the left (shape 2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1" unit="rad/s" displayUnit="deg/s"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="x_centre" valueReference="150" description="Circle centre x (shape 2)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="y_centre" valueReference="151" description="Circle centre y (shape 2)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies="" dependenciesKind=""/>
      <Unknown index="2" dependencies="" dependenciesKind=""/>
      <Unknown index="3" dependencies="" dependenciesKind=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1" dependencies="5" dependenciesKind="dependent"/>
      <Unknown index="2" dependencies="6" dependenciesKind="dependent"/>
      <Unknown index="3" dependencies="7" dependenciesKind="dependent"/>
      <Unknown index="12" dependencies="5 6 7 10 11" dependenciesKind="dependent dependent dependent dependent dependent"/>
      <Unknown index="13" dependencies="5 6 7 10 11" dependenciesKind="dependent dependent dependent dependent dependent"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
