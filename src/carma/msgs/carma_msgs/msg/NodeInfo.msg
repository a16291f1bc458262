# One node in the graph registry.
string name            # fully qualified: /<namespace>/<name>
string state           # lifecycle state: unconfigured, inactive, active, finalized
string[] publishers    # "topic type" pairs, space separated
string[] subscriptions
string[] services
