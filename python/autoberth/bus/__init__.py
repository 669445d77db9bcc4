"""The CAN bus: the DBC codec, the EVC rig on a python-can bus, geodesy and the CAN plant."""
