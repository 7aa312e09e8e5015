<?xml version="1.0" encoding="UTF-8"?>
<!-- libcosim system: VFS bearing coupled to the base-isolated shear building.
     Run from this directory (dist/ after `python build.py`), e.g.
     CosimExecution.from_osp_config_file("dist/OspSystemStructure.xml").
     The structure's built-in ground motion is a bi-directional harmonic pulse (0.15 g, 1.5 s,
     3 cycles); change the InitialValues or set ground_motion_file to drive it with a record. -->
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.0</StartTime>
  <BaseStepSize>0.001</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="bearing" source="VFSBearing.fmu" stepSize="0.001">
      <InitialValues>
        <InitialValue variable="W"><Real value="3922660.0"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="building" source="ShearBuilding.fmu" stepSize="0.001">
      <InitialValues>
        <InitialValue variable="n_stories"><Integer value="3"/></InitialValue>
        <InitialValue variable="pulse_amplitude_x"><Real value="1.4709975"/></InitialValue>
        <InitialValue variable="pulse_amplitude_y"><Real value="1.4709975"/></InitialValue>
        <InitialValue variable="pulse_period"><Real value="1.5"/></InitialValue>
        <InitialValue variable="pulse_cycles"><Real value="3.0"/></InitialValue>
      </InitialValues>
    </Simulator>
  </Simulators>
  <Connections>
    <VariableConnection><Variable simulator="building" name="ux"/><Variable simulator="bearing" name="ux"/></VariableConnection>
    <VariableConnection><Variable simulator="building" name="uy"/><Variable simulator="bearing" name="uy"/></VariableConnection>
    <VariableConnection><Variable simulator="building" name="vx"/><Variable simulator="bearing" name="vx"/></VariableConnection>
    <VariableConnection><Variable simulator="building" name="vy"/><Variable simulator="bearing" name="vy"/></VariableConnection>
    <VariableConnection><Variable simulator="building" name="W"/><Variable simulator="bearing" name="W"/></VariableConnection>
    <VariableConnection><Variable simulator="bearing" name="Fx"/><Variable simulator="building" name="Fx"/></VariableConnection>
    <VariableConnection><Variable simulator="bearing" name="Fy"/><Variable simulator="building" name="Fy"/></VariableConnection>
  </Connections>
</OspSystemStructure>
