# A fixed-size sample for the transport experiment of `make bench`
# (python -m elhs_bringup.pingpong --message bounded), not used by the suite's nodes:
# CylinderState's fields without the Header's frame_id string, so that the type is
# bounded and plain, the condition for Fast DDS to deliver it by data sharing.

builtin_interfaces/Time stamp  # time of sampling
uint64 seq                     # sample sequence number (-)
float64[6] values              # position (m), p1, p2, supply (Pa), valve command (V), spare
uint32 flags                   # bits as in CylinderState
