<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="DiffDriveRobot" guid="{d4b972e6-5d9a-5e3d-b562-73fe8a66dfb1}" description="Two-wheel differential-drive robot with DC motors, gearboxes and current-limiting drivers" author="diffdrive-fmu contributors" version="0.1.0" copyright="Copyright (c) 2026 diffdrive-fmu contributors" license="MIT OR Apache-2.0" generationTool="diffdrive-fmu 0.1.0" generationDateAndTime="2026-12-13T00:00:00Z" variableNamingConvention="flat" numberOfEventIndicators="8">
  <ModelExchange modelIdentifier="DiffDriveRobot" needsExecutionTool="false" completedIntegratorStepNotNeeded="true" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="true"/>
  <CoSimulation modelIdentifier="DiffDriveRobot" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="m">
      <BaseUnit m="1"/>
      <DisplayUnit name="mm" factor="1000"/>
    </Unit>
    <Unit name="rad">
      <BaseUnit rad="1"/>
      <DisplayUnit name="deg" factor="57.29577951308232"/>
    </Unit>
    <Unit name="kg">
      <BaseUnit kg="1"/>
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
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit s="-1" rad="1"/>
      <DisplayUnit name="rpm" factor="9.549296585513721"/>
      <DisplayUnit name="deg/s" factor="57.29577951308232"/>
    </Unit>
    <Unit name="N.m">
      <BaseUnit kg="1" m="2" s="-2"/>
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
    <Unit name="rad/s2">
      <BaseUnit s="-2" rad="1"/>
      <DisplayUnit name="deg/s2" factor="57.29577951308232"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
    <Unit name="A/s">
      <BaseUnit s="-1" A="1"/>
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
  <DefaultExperiment startTime="0" stopTime="10" tolerance="0.000001" stepSize="0.001"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="u_R" valueReference="1" description="Commanded voltage of the right motor" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="u_L" valueReference="2" description="Commanded voltage of the left motor" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="tau_zR" valueReference="3" description="Disturbance torque on the right wheel (positive brakes)" causality="input" variability="continuous">
      <Real start="0" unit="N.m"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="tau_zL" valueReference="4" description="Disturbance torque on the left wheel (positive brakes)" causality="input" variability="continuous">
      <Real start="0" unit="N.m"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="x" valueReference="10" description="Position x of the reference point P" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="y" valueReference="11" description="Position y of the reference point P" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="phi" valueReference="12" description="Heading (not wrapped)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="v" valueReference="13" description="Linear velocity" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="omega" valueReference="14" description="Angular velocity" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s" displayUnit="deg/s"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="omega_R" valueReference="15" description="Right wheel angular velocity, eq. (6)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s" displayUnit="rpm"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="omega_L" valueReference="16" description="Left wheel angular velocity, eq. (6)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s" displayUnit="rpm"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="i_R" valueReference="17" description="Right armature current" causality="output" variability="continuous" initial="calculated">
      <Real unit="A"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="i_L" valueReference="18" description="Left armature current" causality="output" variability="continuous" initial="calculated">
      <Real unit="A"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="u_R_applied" valueReference="19" description="Voltage the right driver applies after its voltage and current limits" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="u_L_applied" valueReference="20" description="Voltage the left driver applies after its voltage and current limits" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="der(x)" valueReference="30" description="Rate of x, eq. (2)" causality="local" variability="continuous">
      <Real unit="m/s" derivative="5"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="der(y)" valueReference="31" description="Rate of y, eq. (2)" causality="local" variability="continuous">
      <Real unit="m/s" derivative="6"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="der(phi)" valueReference="32" description="Rate of the heading, omega" causality="local" variability="continuous">
      <Real unit="rad/s" displayUnit="deg/s" derivative="7"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="der(v)" valueReference="33" description="Forward acceleration, eq. (10)" causality="local" variability="continuous">
      <Real unit="m/s2" derivative="8"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="der(omega)" valueReference="34" description="Angular acceleration, eq. (11)" causality="local" variability="continuous">
      <Real unit="rad/s2" displayUnit="deg/s2" derivative="9"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="der(i_R)" valueReference="35" description="Rate of the right current, eq. (15) with the driver&apos;s limits" causality="local" variability="continuous">
      <Real unit="A/s" derivative="12"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="der(i_L)" valueReference="36" description="Rate of the left current, eq. (16) with the driver&apos;s limits" causality="local" variability="continuous">
      <Real unit="A/s" derivative="13"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="r" valueReference="100" description="Wheel radius (Table 1)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.025" unit="m" displayUnit="mm" min="0.000001"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="b" valueReference="101" description="Half the distance between the wheels (Table 1)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.035" unit="m" displayUnit="mm" min="0.000001"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="d" valueReference="102" description="Offset of the centre of gravity ahead of the axle midpoint (Table 1)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.005" unit="m" displayUnit="mm"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="M" valueReference="103" description="Robot mass including wheels and motors (Table 1)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.5" unit="kg" min="0.000000001"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="I_c" valueReference="104" description="Moment of inertia about the centre of gravity (Table 1)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0005" unit="kg.m2" min="0.000000000001"/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="rotor_inertia" valueReference="105" description="Add the reflected rotor inertia N^2 J_r to each wheel (off in the paper)" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="x0" valueReference="140" description="Initial x" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="m"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="y0" valueReference="141" description="Initial y" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="m"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="phi0" valueReference="142" description="Initial heading" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- index 32 -->
    <ScalarVariable name="N" valueReference="120" description="Gearbox ratio 1:N (80/12)" causality="parameter" variability="fixed" initial="exact">
      <Real start="6.666666666666667" min="0.000000001"/>
    </ScalarVariable>
    <!-- index 33 -->
    <ScalarVariable name="K_tau" valueReference="121" description="Motor torque constant; also the back-EMF constant in V.s/rad" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0068105" unit="N.m/A" min="0.000000000001"/>
    </ScalarVariable>
    <!-- index 34 -->
    <ScalarVariable name="R_a" valueReference="122" description="Armature (terminal) resistance" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.9083" unit="Ohm" min="0.000000001"/>
    </ScalarVariable>
    <!-- index 35 -->
    <ScalarVariable name="L_a" valueReference="123" description="Armature inductance" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00004417" unit="H" min="0.000000000001"/>
    </ScalarVariable>
    <!-- index 36 -->
    <ScalarVariable name="B_e" valueReference="124" description="Equivalent viscous friction at the wheel axle" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.000040447" unit="N.m.s/rad" min="0"/>
    </ScalarVariable>
    <!-- index 37 -->
    <ScalarVariable name="J_r" valueReference="125" description="Rotor inertia; N^2 J_r is added at the wheel only when rotor_inertia is true" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00000027" unit="kg.m2" min="0"/>
    </ScalarVariable>
    <!-- index 38 -->
    <ScalarVariable name="U_min" valueReference="126" description="Lower bound of the driver&apos;s output voltage (Table 3)" causality="parameter" variability="tunable" initial="exact">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <!-- index 39 -->
    <ScalarVariable name="U_max" valueReference="127" description="Upper bound of the driver&apos;s output voltage (Table 3)" causality="parameter" variability="tunable" initial="exact">
      <Real start="4" unit="V"/>
    </ScalarVariable>
    <!-- index 40 -->
    <ScalarVariable name="I_max" valueReference="128" description="Current limit: the driver clamps the voltage to e_b +- R_a I_max" causality="parameter" variability="tunable" initial="exact">
      <Real start="1" unit="A" min="0.000000001"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies="5 6 7 8 9 12 13" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="6" dependencies="5 6 7 8 9 12 13" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="7" dependencies="5 6 7 8 9 12 13" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="8" dependencies="5 6 7 8 9 12 13" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="9" dependencies="5 6 7 8 9 12 13" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="10" dependencies="5 6 7 8 9 12 13" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="11" dependencies="5 6 7 8 9 12 13" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="12" dependencies="5 6 7 8 9 12 13" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="13" dependencies="5 6 7 8 9 12 13" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="14" dependencies="1 5 6 7 8 9 12 13" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="15" dependencies="2 5 6 7 8 9 12 13" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent"/>
    </Outputs>
    <Derivatives>
      <Unknown index="16" dependencies="7 8 9" dependenciesKind="dependent dependent dependent"/>
      <Unknown index="17" dependencies="7 8 9" dependenciesKind="dependent dependent dependent"/>
      <Unknown index="18" dependencies="9" dependenciesKind="dependent"/>
      <Unknown index="19" dependencies="3 4 8 9 12 13" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="20" dependencies="3 4 8 9 12 13" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="21" dependencies="1 8 9 12" dependenciesKind="dependent dependent dependent dependent"/>
      <Unknown index="22" dependencies="2 8 9 13" dependenciesKind="dependent dependent dependent dependent"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="5" dependencies="29" dependenciesKind="dependent"/>
      <Unknown index="6" dependencies="30" dependenciesKind="dependent"/>
      <Unknown index="7" dependencies="31" dependenciesKind="dependent"/>
      <Unknown index="8" dependencies="" dependenciesKind=""/>
      <Unknown index="9" dependencies="" dependenciesKind=""/>
      <Unknown index="10" dependencies="" dependenciesKind=""/>
      <Unknown index="11" dependencies="" dependenciesKind=""/>
      <Unknown index="12" dependencies="" dependenciesKind=""/>
      <Unknown index="13" dependencies="" dependenciesKind=""/>
      <Unknown index="14" dependencies="1" dependenciesKind="dependent"/>
      <Unknown index="15" dependencies="2" dependenciesKind="dependent"/>
      <Unknown index="16" dependencies="23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="17" dependencies="23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="18" dependencies="23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="19" dependencies="3 4 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="20" dependencies="3 4 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="21" dependencies="1 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="22" dependencies="2 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
