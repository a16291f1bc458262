# A planned path (J2735 messageId 242): the current location and ECEF points 0.1 s apart.
MobilityHeader m_header
MobilityLocation location
MobilityLocation[] trajectory
