<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="InverseNeuralController" guid="{a0742cd4-e545-542f-9751-540b164b3d78}" description="Direct-inverse neural wheel-speed controller, eq. (23), with trained weights in its resources" author="diffdrive-fmu contributors" version="0.1.0" copyright="Copyright (c) 2026 diffdrive-fmu contributors" license="MIT OR Apache-2.0" generationTool="diffdrive-fmu 0.1.0" generationDateAndTime="2026-12-13T00:00:00Z" variableNamingConvention="flat" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="InverseNeuralController" needsExecutionTool="false" completedIntegratorStepNotNeeded="true" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <CoSimulation modelIdentifier="InverseNeuralController" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="s">
      <BaseUnit s="1"/>
      <DisplayUnit name="ms" factor="1000"/>
    </Unit>
    <Unit name="V">
      <BaseUnit kg="1" m="2" s="-3" A="-1"/>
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
  <DefaultExperiment startTime="0" stopTime="1" tolerance="0.000001" stepSize="0.005"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="omega_ref" valueReference="1" description="Reference wheel angular velocity: w(k+1) of eq. (23)" causality="input" variability="continuous">
      <Real start="0" unit="rad/s" displayUnit="rpm"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="omega" valueReference="2" description="Measured wheel angular velocity: omega(k) of eq. (23)" causality="input" variability="continuous">
      <Real start="0" unit="rad/s" displayUnit="rpm"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="u" valueReference="10" description="Motor voltage command u(k), eq. (23), saturated; held between samples" causality="output" variability="discrete" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="Ts" valueReference="100" description="Sample period dt_INN (Section 5); must equal the weights&apos; dt" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.005" unit="s" displayUnit="ms" min="0.000000001"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="weights_file" valueReference="101" description="Path or file: URI of a weights file to use instead of the shipped resources/weights.json (empty: the shipped one)" causality="parameter" variability="fixed" initial="exact">
      <String start=""/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="U_min" valueReference="102" description="Lower limit of the output u (Table 3)" causality="parameter" variability="tunable" initial="exact">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="U_max" valueReference="103" description="Upper limit of the output u (Table 3)" causality="parameter" variability="tunable" initial="exact">
      <Real start="4" unit="V"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies="1 2" dependenciesKind="dependent dependent"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3" dependencies="1 2 6 7" dependenciesKind="dependent dependent dependent dependent"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
