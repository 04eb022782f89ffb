<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="WheelDrive" guid="{c9ea72c4-f0a1-5f4f-94be-e96952163330}" description="One wheel of the robot: DC motor, gearbox, equivalent load and current-limiting driver" author="diffdrive-fmu contributors" version="0.1.0" copyright="Copyright (c) 2026 diffdrive-fmu contributors" license="MIT OR Apache-2.0" generationTool="diffdrive-fmu 0.1.0" generationDateAndTime="2026-12-13T00:00:00Z" variableNamingConvention="flat" numberOfEventIndicators="4">
  <ModelExchange modelIdentifier="WheelDrive" needsExecutionTool="false" completedIntegratorStepNotNeeded="true" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="true"/>
  <CoSimulation modelIdentifier="WheelDrive" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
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
  <DefaultExperiment startTime="0" stopTime="1" tolerance="0.000001" stepSize="0.001"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="u" valueReference="1" description="Commanded motor voltage" causality="input" variability="continuous">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="tau_z" valueReference="2" description="Disturbance torque on the wheel (positive brakes)" causality="input" variability="continuous">
      <Real start="0" unit="N.m"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="omega" valueReference="10" description="Wheel angular velocity" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s" displayUnit="rpm" nominal="50"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="i" valueReference="11" description="Armature current" causality="output" variability="continuous" initial="calculated">
      <Real unit="A" nominal="1"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="u_applied" valueReference="12" description="Voltage the driver applies after its voltage and current limits" causality="output" variability="continuous" initial="calculated">
      <Real unit="V"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="der(omega)" valueReference="30" description="Wheel angular acceleration, eq. (14)" causality="local" variability="continuous">
      <Real unit="rad/s2" derivative="3"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="der(i)" valueReference="31" description="Rate of the armature current, eq. (15) with the driver&apos;s limits" causality="local" variability="continuous">
      <Real unit="A/s" derivative="4"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="J_e" valueReference="100" description="Equivalent load inertia at the wheel axle, (M/2) r^2" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00015625" unit="kg.m2" min="0.000000000001"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="rotor_inertia" valueReference="101" description="Add the reflected rotor inertia N^2 J_r to J_e, eq. (13)" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="omega0" valueReference="110" description="Initial wheel angular velocity (the current starts at 0)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0" unit="rad/s" displayUnit="rpm"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="N" valueReference="120" description="Gearbox ratio 1:N (80/12)" causality="parameter" variability="fixed" initial="exact">
      <Real start="6.666666666666667" min="0.000000001"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="K_tau" valueReference="121" description="Motor torque constant; also the back-EMF constant in V.s/rad" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0068105" unit="N.m/A" min="0.000000000001"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="R_a" valueReference="122" description="Armature (terminal) resistance" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.9083" unit="Ohm" min="0.000000001"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="L_a" valueReference="123" description="Armature inductance" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00004417" unit="H" min="0.000000000001"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="B_e" valueReference="124" description="Equivalent viscous friction at the wheel axle" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.000040447" unit="N.m.s/rad" min="0"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="J_r" valueReference="125" description="Rotor inertia; N^2 J_r is added at the wheel only when rotor_inertia is true" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.00000027" unit="kg.m2" min="0"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="U_min" valueReference="126" description="Lower bound of the driver&apos;s output voltage (Table 3)" causality="parameter" variability="tunable" initial="exact">
      <Real start="0" unit="V"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="U_max" valueReference="127" description="Upper bound of the driver&apos;s output voltage (Table 3)" causality="parameter" variability="tunable" initial="exact">
      <Real start="4" unit="V"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="I_max" valueReference="128" description="Current limit: the driver clamps the voltage to e_b +- R_a I_max" causality="parameter" variability="tunable" initial="exact">
      <Real start="1" unit="A" min="0.000000001"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies="3 4" dependenciesKind="dependent dependent"/>
      <Unknown index="4" dependencies="3 4" dependenciesKind="dependent dependent"/>
      <Unknown index="5" dependencies="1 3 4" dependenciesKind="dependent dependent dependent"/>
    </Outputs>
    <Derivatives>
      <Unknown index="6" dependencies="2 3 4" dependenciesKind="dependent dependent dependent"/>
      <Unknown index="7" dependencies="1 3 4" dependenciesKind="dependent dependent dependent"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3" dependencies="10" dependenciesKind="dependent"/>
      <Unknown index="4" dependencies="" dependenciesKind=""/>
      <Unknown index="5" dependencies="1" dependenciesKind="dependent"/>
      <Unknown index="6" dependencies="2 8 9 10 11 12 13 14 15 16 17 18 19" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="7" dependencies="1 8 9 10 11 12 13 14 15 16 17 18 19" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent dependent"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
