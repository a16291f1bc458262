# Header of CARMA's mobility messages (J2735 TestMessage00..03).
std_msgs/Header header            # stamp: time of reception (inbound) or of sending (outbound)
string sender_id                  # hostStaticId (2..16 characters, e.g. the vehicle id)
string recipient_id               # targetStaticId; BROADCAST for everyone
string sender_bsm_id              # hostBSMId: the sender's BSM temporary id, 8 hex characters
string plan_id                    # 36-character UUID
uint64 timestamp_ms               # ms since the Unix epoch (19-digit string on the air)
string BROADCAST=UNSET
