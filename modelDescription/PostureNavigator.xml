<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="PostureNavigator" guid="{27c48b3f-8be8-5e60-8719-21973759b569}" description="Posture navigation controller of a differential-drive robot, eqs. (25)-(35), with wheel references by eq. (6)" author="diffdrive-fmu contributors" version="0.1.0" copyright="Copyright (c) 2026 diffdrive-fmu contributors" license="MIT OR Apache-2.0" generationTool="diffdrive-fmu 0.1.0" generationDateAndTime="2026-12-13T00:00:00Z" variableNamingConvention="flat" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="PostureNavigator" needsExecutionTool="false" completedIntegratorStepNotNeeded="true" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <CoSimulation modelIdentifier="PostureNavigator" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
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
    <Unit name="1/s">
      <BaseUnit s="-1"/>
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
    <ScalarVariable name="x" valueReference="1" description="Robot position x of its reference point P, eq. (1)" causality="input" variability="continuous">
      <Real start="0" unit="m"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="y" valueReference="2" description="Robot position y of its reference point P, eq. (1)" causality="input" variability="continuous">
      <Real start="0" unit="m"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="phi" valueReference="3" description="Robot heading, eq. (1) (need not be wrapped)" causality="input" variability="continuous">
      <Real start="0" unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="x_ref" valueReference="4" description="Reference position x, eq. (27)" causality="input" variability="continuous">
      <Real start="0" unit="m"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="y_ref" valueReference="5" description="Reference position y, eq. (27)" causality="input" variability="continuous">
      <Real start="0" unit="m"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="phi_ref" valueReference="6" description="Reference heading, eq. (29)" causality="input" variability="continuous">
      <Real start="0" unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="v_ref" valueReference="10" description="Reference linear velocity k_rho rho, eq. (31), limited to v_max" causality="output" variability="discrete" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="omega_ref" valueReference="11" description="Reference angular velocity, eq. (32), limited to omega_max" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s" displayUnit="deg/s"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="omega_Rref" valueReference="12" description="Right wheel reference (v_ref + b omega_ref)/r, eq. (6)" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s" displayUnit="rpm"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="omega_Lref" valueReference="13" description="Left wheel reference (v_ref - b omega_ref)/r, eq. (6)" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s" displayUnit="rpm"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="rho" valueReference="14" description="Distance of the navigated point to the reference, eq. (27)" causality="output" variability="discrete" initial="calculated">
      <Real unit="m" displayUnit="mm"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="alpha" valueReference="15" description="Heading error, eq. (28) with atan2, in (-pi, pi]" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="beta" valueReference="16" description="Final-heading error, eq. (29), in (-pi, pi]" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="k_rho" valueReference="100" description="Gain of rho in (31), eq. (37); (35): k_rho &gt; 0" causality="parameter" variability="fixed" initial="exact">
      <Real start="2" unit="1/s"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="k_alpha" valueReference="101" description="Gain of alpha in (32), eq. (37); (35): k_alpha &gt; k_rho" causality="parameter" variability="fixed" initial="exact">
      <Real start="5" unit="1/s"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="k_beta" valueReference="102" description="Gain of beta in (32), eq. (37); (35): k_beta &lt; 0" causality="parameter" variability="fixed" initial="exact">
      <Real start="-1" unit="1/s"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="v_max" valueReference="103" description="Limit of |v_ref| (Table 3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1" unit="m/s" min="0"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="omega_max" valueReference="104" description="Limit of |omega_ref| (Table 3)" causality="parameter" variability="fixed" initial="exact">
      <Real start="3" unit="rad/s" displayUnit="deg/s" min="0"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="Ts" valueReference="105" description="Sample period dt_nav (Section 5)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.01" unit="s" displayUnit="ms" min="0.000000001"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="r" valueReference="106" description="Wheel radius for eq. (6) (Table 1)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.025" unit="m" displayUnit="mm" min="0.000001"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="b" valueReference="107" description="Half the distance between the wheels for eq. (6) (Table 1)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.035" unit="m" displayUnit="mm" min="0.000001"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="nav_offset" valueReference="108" description="Navigated point ahead of P along the heading; -d: the axle midpoint, where (30) holds" causality="parameter" variability="fixed" initial="exact">
      <Real start="-0.005" unit="m" displayUnit="mm"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="rho_goal" valueReference="109" description="Goal disc: for rho &lt; rho_goal, v_ref = 0 and omega_ref = k_alpha wrap(phi_ref - phi) (the law (25)-(35) is singular at rho = 0); 0: the paper&apos;s law everywhere" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0000001" unit="m" displayUnit="mm" min="0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="7" dependencies="1 2 3 4 5 6" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="8" dependencies="1 2 3 4 5 6" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="9" dependencies="1 2 3 4 5 6" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="10" dependencies="1 2 3 4 5 6" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="11" dependencies="1 2 3 4 5 6" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="12" dependencies="1 2 3 4 5 6" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="13" dependencies="1 2 3 4 5 6" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="7" dependencies="1 2 3 4 5 6 14 15 16 17 18 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="8" dependencies="1 2 3 4 5 6 14 15 16 17 18 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="9" dependencies="1 2 3 4 5 6 14 15 16 17 18 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="10" dependencies="1 2 3 4 5 6 14 15 16 17 18 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="11" dependencies="1 2 3 4 5 6 14 15 16 17 18 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="12" dependencies="1 2 3 4 5 6 14 15 16 17 18 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="13" dependencies="1 2 3 4 5 6 14 15 16 17 18 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
