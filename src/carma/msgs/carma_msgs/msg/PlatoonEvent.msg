# One platooning event of the host: /<vehicle>/guidance/platooning/events.
# Negotiations (requests, answers, timeouts), joins, departures, handovers, member losses
# and ACC fallbacks, so that they show in the report and in a recording.
std_msgs/Header header
string event                     # see EVENTS in carma.plugins.platooning.plugin
string platoon_id                # the host's platoon id after the event
string other_id                  # the other vehicle concerned (joiner, leader, lost member; "" if none)
string detail                    # one line, human readable
