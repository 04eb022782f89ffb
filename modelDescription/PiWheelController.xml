<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="PiWheelController" guid="{b09dd813-b8b0-5aae-a412-5702ac7604e7}" description="Discrete PI wheel-speed controller with pole-placement design and anti-windup, eqs. (21)-(22)" author="diffdrive-fmu contributors" version="0.1.0" copyright="Copyright (c) 2026 diffdrive-fmu contributors" license="MIT OR Apache-2.0" generationTool="diffdrive-fmu 0.1.0" generationDateAndTime="2026-12-13T00:00:00Z" variableNamingConvention="flat" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="PiWheelController" needsExecutionTool="false" completedIntegratorStepNotNeeded="true" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <CoSimulation modelIdentifier="PiWheelController" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="s">
      <BaseUnit s="1"/>
      <DisplayUnit name="ms" factor="1000"/>
    </Unit>
    <Unit name="A">
      <BaseUnit A="1"/>
    </Unit>
    <Unit name="V">
      <BaseUnit kg="1" m="2" s="-3" A="-1"/>
    </Unit>
    <Unit name="Ohm">
      <BaseUnit kg="1" m="2" s="-3" A="-2"/>
    </Unit>
    <Unit name="H">
      <BaseUnit kg="1" m="2" s="-2" A="-2"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit s="-1" rad="1"/>
      <DisplayUnit name="rpm" factor="9.549296585513721"/>
      <DisplayUnit name="deg/s" factor="57.29577951308232"/>
    </Unit>
    <Unit name="N.m/A">
      <BaseUnit kg="1" m="2" s="-2" A="-1"/>
    </Unit>
    <Unit name="N.m.s/rad">
      <BaseUnit kg="1" m="2" s="-1" rad="-1"/>
    </Unit>
    <Unit name="kg.m2">
      <BaseUnit kg="1" m="2"/>
    </Unit>
    <Unit name="1/s">
      <BaseUnit s="-1"/>
    </Unit>
    <Unit name="V.s/rad">
      <BaseUnit kg="1" m="2" s="-2" A="-1" rad="-1"/>
    </Unit>
    <Unit name="V/rad">
      <BaseUnit kg="1" m="2" s="-3" A="-1" rad="-1"/>
    </Unit>
    <Unit name="rad/(s.V)">
      <BaseUnit kg="-1" m="-2" s="2" A="1" rad="1"/>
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
  <DefaultExperiment startTime="0" stopTime="1" tolerance="0.000001" stepSize="0.002"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="omega_ref" valueReference="1" description="Reference wheel angular velocity, eq. (18)" causality="input" variability="continuous">
      <Real start="0" unit="rad/s" displayUnit="rpm"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="omega" valueReference="2" description="Measured wheel angular velocity, eq. (18)" causality="input" variability="continuous">
      <Real start="0" unit="rad/s" displayUnit="rpm"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="u" valueReference="10" description="Motor voltage command, eq. (22), saturated; held between samples" causality="output" variability="discrete" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="Ts" valueReference="100" description="Sample period dt_PI (Table 2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.002" unit="s" displayUnit="ms" min="0.000000001"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="use_pole_placement" valueReference="101" description="Design r0, r_-1 from the poles (Table 2); false: use r0_user, r_1_user" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="r0_user" valueReference="102" description="Proportional gain r0 of (21) when use_pole_placement is false" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.1499" unit="V.s/rad"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="r_1_user" valueReference="103" description="Integral gain r_-1 of (21) when use_pole_placement is false" causality="parameter" variability="fixed" initial="exact">
      <Real start="2.9529" unit="V/rad"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="pole_re" valueReference="104" description="Real part of the closed-loop poles p1, p2 (Table 2); negative" causality="parameter" variability="fixed" initial="exact">
      <Real start="-15" unit="1/s"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="pole_im" valueReference="105" description="Imaginary part of the closed-loop poles p1, p2 (Table 2)" causality="parameter" variability="fixed" initial="exact">
      <Real start="15" unit="1/s"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="discretization" valueReference="106" description="Discretization of (21) into (22): 1 backward rectangle, 2 Tustin" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="J_e" valueReference="107" description="Equivalent load inertia at the wheel, (M/2) r^2, for eq. (19)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00015625" unit="kg.m2" min="0.000000000001"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="r0" valueReference="150" description="Proportional gain r0 in use, eq. (21) (Table 2: 0.1598, a typo)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="V.s/rad"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="r_1" valueReference="151" description="Integral gain r_-1 in use, eq. (21) (Table 2: 2.9529)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="V/rad"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="q0" valueReference="152" description="Discrete gain q0 of eq. (22)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="V.s/rad"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="q1" valueReference="153" description="Discrete gain q1 of eq. (22)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="V.s/rad"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="Z" valueReference="154" description="Gain Z of the wheel, eqs. (19)-(20) (eq. 36: 21.23)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="rad/(s.V)"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="T1" valueReference="155" description="Electrical time constant T1, eqs. (19)-(20) (eq. 36: 2.3216e-5)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="s" displayUnit="ms"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="T2" valueReference="156" description="Mechanical time constant T2, eqs. (19)-(20) (eq. 36: 0.1394)" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real unit="s" displayUnit="ms"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="N" valueReference="120" description="Gearbox ratio 1:N (80/12)" causality="parameter" variability="fixed" initial="exact">
      <Real start="6.666666666666667" min="0.000000001"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="K_tau" valueReference="121" description="Motor torque constant; also the back-EMF constant in V.s/rad" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0068105" unit="N.m/A" min="0.000000000001"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="R_a" valueReference="122" description="Armature (terminal) resistance" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.9083" unit="Ohm" min="0.000000001"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="L_a" valueReference="123" description="Armature inductance" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00004417" unit="H" min="0.000000000001"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="B_e" valueReference="124" description="Equivalent viscous friction at the wheel axle" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.000040447" unit="N.m.s/rad" min="0"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="J_r" valueReference="125" description="Not used by the controller" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00000027" unit="kg.m2" min="0"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="U_min" valueReference="126" description="Lower limit of the output u (Table 3)" causality="parameter" variability="tunable" initial="exact">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="U_max" valueReference="127" description="Upper limit of the output u (Table 3)" causality="parameter" variability="tunable" initial="exact">
      <Real start="4" unit="V"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="I_max" valueReference="128" description="Not used by the controller" causality="parameter" variability="tunable" initial="exact">
      <Real start="1" unit="A" min="0.000000001"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies="1 2" dependenciesKind="dependent dependent"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3" dependencies="1 2 4 5 6 7 8 9 10 11 19 20 21 22 23 25 26" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="12" dependencies="5 6 7 8 9 11 19 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="13" dependencies="5 6 7 8 9 11 19 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="14" dependencies="4 5 6 7 8 9 10 11 19 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="15" dependencies="4 5 6 7 8 9 10 11 19 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="16" dependencies="11 19 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="17" dependencies="11 19 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="18" dependencies="11 19 20 21 22 23" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
