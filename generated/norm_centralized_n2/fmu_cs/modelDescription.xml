<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="gplc_norm_centralized_n2_cs" guid="{a5ce461f-8acd-5653-834b-70176ca9dea8}" description="2 agents (norm-centralized) under GPLC control, closed loop" generationTool="gplc-sym 0.1.0 / CasADi 3.8.2; model sha256 bd9d8da8d340844c76a60585e5b804c22b8bc325821567ff956b7e1ac7d8f919" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="gplc_norm_centralized_n2_cs" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0">
    <SourceFiles>
      <File name="engine.c" />
      <File name="fmi2.c" />
      <File name="gplc_norm_centralized_n2_cs.c" />
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="J" />
    <Unit name="N" />
    <Unit name="kg" />
    <Unit name="m" />
    <Unit name="m/s" />
    <Unit name="rad/s" />
    <Unit name="s" />
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="errors" />
  </LogCategories>
  <DefaultExperiment startTime="0.0" stepSize="0.005" />
  <ModelVariables>
    <ScalarVariable name="agent[0].mass" valueReference="0" description="mass of the agent" causality="parameter" variability="fixed" initial="exact">
      <Real start="10.0" unit="kg" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].mass" valueReference="1" description="mass of the agent" causality="parameter" variability="fixed" initial="exact">
      <Real start="10.0" unit="kg" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].buffer_x" valueReference="2" description="buffer half-size along an axis (radius for norm-based formulations)" causality="parameter" variability="fixed" initial="exact">
      <Real start="6.0" unit="m" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].buffer_y" valueReference="3" description="buffer half-size along an axis (radius for norm-based formulations)" causality="parameter" variability="fixed" initial="exact">
      <Real start="6.0" unit="m" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].buffer_x" valueReference="4" description="buffer half-size along an axis (radius for norm-based formulations)" causality="parameter" variability="fixed" initial="exact">
      <Real start="6.0" unit="m" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].buffer_y" valueReference="5" description="buffer half-size along an axis (radius for norm-based formulations)" causality="parameter" variability="fixed" initial="exact">
      <Real start="6.0" unit="m" />
    </ScalarVariable>
    <ScalarVariable name="omega" valueReference="6" description="natural frequency of the constraint oscillator" causality="parameter" variability="fixed" initial="exact">
      <Real start="2.0" unit="rad/s" />
    </ScalarVariable>
    <ScalarVariable name="zeta" valueReference="7" description="damping ratio of the constraint oscillator" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.5" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].x0" valueReference="8" description="initial position of agent 0 (x)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="m" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].y0" valueReference="9" description="initial position of agent 0 (y)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="m" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].x0" valueReference="10" description="initial position of agent 1 (x)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="m" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].y0" valueReference="11" description="initial position of agent 1 (y)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="m" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].vx0" valueReference="12" description="initial velocity of agent 0 (x)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="m/s" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].vy0" valueReference="13" description="initial velocity of agent 0 (y)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="m/s" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].vx0" valueReference="14" description="initial velocity of agent 1 (x)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="m/s" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].vy0" valueReference="15" description="initial velocity of agent 1 (y)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="m/s" />
    </ScalarVariable>
    <ScalarVariable name="step" valueReference="16" description="fixed RK4 substep of the FMU's integration" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.005" unit="s" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].x" valueReference="17" description="position of agent 0 (x)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].y" valueReference="18" description="position of agent 0 (y)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].x" valueReference="19" description="position of agent 1 (x)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].y" valueReference="20" description="position of agent 1 (y)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].vx" valueReference="21" description="velocity of agent 0 (x)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].vy" valueReference="22" description="velocity of agent 0 (y)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].vx" valueReference="23" description="velocity of agent 1 (x)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].vy" valueReference="24" description="velocity of agent 1 (y)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s" />
    </ScalarVariable>
    <ScalarVariable name="energy" valueReference="25" description="work done by the control forces since t = 0" causality="output" variability="continuous" initial="calculated">
      <Real unit="J" />
    </ScalarVariable>
    <ScalarVariable name="der(agent[0].x)" valueReference="26" description="time derivative of agent[0].x" causality="local" variability="continuous" initial="calculated">
      <Real derivative="18" />
    </ScalarVariable>
    <ScalarVariable name="der(agent[0].y)" valueReference="27" description="time derivative of agent[0].y" causality="local" variability="continuous" initial="calculated">
      <Real derivative="19" />
    </ScalarVariable>
    <ScalarVariable name="der(agent[1].x)" valueReference="28" description="time derivative of agent[1].x" causality="local" variability="continuous" initial="calculated">
      <Real derivative="20" />
    </ScalarVariable>
    <ScalarVariable name="der(agent[1].y)" valueReference="29" description="time derivative of agent[1].y" causality="local" variability="continuous" initial="calculated">
      <Real derivative="21" />
    </ScalarVariable>
    <ScalarVariable name="der(agent[0].vx)" valueReference="30" description="time derivative of agent[0].vx" causality="local" variability="continuous" initial="calculated">
      <Real derivative="22" />
    </ScalarVariable>
    <ScalarVariable name="der(agent[0].vy)" valueReference="31" description="time derivative of agent[0].vy" causality="local" variability="continuous" initial="calculated">
      <Real derivative="23" />
    </ScalarVariable>
    <ScalarVariable name="der(agent[1].vx)" valueReference="32" description="time derivative of agent[1].vx" causality="local" variability="continuous" initial="calculated">
      <Real derivative="24" />
    </ScalarVariable>
    <ScalarVariable name="der(agent[1].vy)" valueReference="33" description="time derivative of agent[1].vy" causality="local" variability="continuous" initial="calculated">
      <Real derivative="25" />
    </ScalarVariable>
    <ScalarVariable name="der(energy)" valueReference="34" description="time derivative of energy" causality="local" variability="continuous" initial="calculated">
      <Real derivative="26" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].fx" valueReference="35" description="control force of agent 0 (x)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].fy" valueReference="36" description="control force of agent 0 (y)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].fx" valueReference="37" description="control force of agent 1 (x)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].fy" valueReference="38" description="control force of agent 1 (y)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].fx_applied" valueReference="39" description="applied force of agent 0 (x)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N" />
    </ScalarVariable>
    <ScalarVariable name="agent[0].fy_applied" valueReference="40" description="applied force of agent 0 (y)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].fx_applied" valueReference="41" description="applied force of agent 1 (x)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N" />
    </ScalarVariable>
    <ScalarVariable name="agent[1].fy_applied" valueReference="42" description="applied force of agent 1 (y)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N" />
    </ScalarVariable>
    <ScalarVariable name="active_count" valueReference="43" description="number of active constraint rows" causality="output" variability="continuous" initial="calculated">
      <Real />
    </ScalarVariable>
    <ScalarVariable name="regularized" valueReference="44" description="1 when an evaluation of the KKT step depended on its regularization" causality="output" variability="continuous" initial="calculated">
      <Real />
    </ScalarVariable>
    <ScalarVariable name="dropped_count" valueReference="45" description="overlapping neighbours left out by the neighbour limit" causality="output" variability="continuous" initial="calculated">
      <Real />
    </ScalarVariable>
    <ScalarVariable name="constraint[0].lambda" valueReference="46" description="multiplier of row norm[0,1]" causality="output" variability="continuous" initial="calculated">
      <Real />
    </ScalarVariable>
    <ScalarVariable name="constraint[0].value" valueReference="47" description="constraint value g of row norm[0,1]" causality="output" variability="continuous" initial="calculated">
      <Real />
    </ScalarVariable>
    <ScalarVariable name="constraint[0].active" valueReference="48" description="1 when active of row norm[0,1]" causality="output" variability="continuous" initial="calculated">
      <Real />
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="18" dependencies="18" />
      <Unknown index="19" dependencies="19" />
      <Unknown index="20" dependencies="20" />
      <Unknown index="21" dependencies="21" />
      <Unknown index="22" dependencies="22" />
      <Unknown index="23" dependencies="23" />
      <Unknown index="24" dependencies="24" />
      <Unknown index="25" dependencies="25" />
      <Unknown index="26" dependencies="26" />
      <Unknown index="36" />
      <Unknown index="37" />
      <Unknown index="38" />
      <Unknown index="39" />
      <Unknown index="40" />
      <Unknown index="41" />
      <Unknown index="42" />
      <Unknown index="43" />
      <Unknown index="44" />
      <Unknown index="45" />
      <Unknown index="46" />
      <Unknown index="47" />
      <Unknown index="48" />
      <Unknown index="49" />
    </Outputs>
    <Derivatives>
      <Unknown index="27" />
      <Unknown index="28" />
      <Unknown index="29" />
      <Unknown index="30" />
      <Unknown index="31" />
      <Unknown index="32" />
      <Unknown index="33" />
      <Unknown index="34" />
      <Unknown index="35" />
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="18" />
      <Unknown index="19" />
      <Unknown index="20" />
      <Unknown index="21" />
      <Unknown index="22" />
      <Unknown index="23" />
      <Unknown index="24" />
      <Unknown index="25" />
      <Unknown index="26" />
      <Unknown index="27" />
      <Unknown index="28" />
      <Unknown index="29" />
      <Unknown index="30" />
      <Unknown index="31" />
      <Unknown index="32" />
      <Unknown index="33" />
      <Unknown index="34" />
      <Unknown index="35" />
      <Unknown index="36" />
      <Unknown index="37" />
      <Unknown index="38" />
      <Unknown index="39" />
      <Unknown index="40" />
      <Unknown index="41" />
      <Unknown index="42" />
      <Unknown index="43" />
      <Unknown index="44" />
      <Unknown index="45" />
      <Unknown index="46" />
      <Unknown index="47" />
      <Unknown index="48" />
      <Unknown index="49" />
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
