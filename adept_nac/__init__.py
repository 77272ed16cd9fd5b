"""Control of the AdeptOne: NAC and IFC laws, joint PD, the controller cycle and its node."""
