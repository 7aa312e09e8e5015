"""The simulated rig: a bearing tester on the CAN bus (servo, sensors, faults), the bearing
model as its specimen."""
