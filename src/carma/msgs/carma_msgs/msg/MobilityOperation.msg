# Strategy-specific operation data (J2735 messageId 243).
MobilityHeader m_header
string strategy
string operation_params
