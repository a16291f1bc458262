string name
string type
string[] publishers    # node names
string[] subscribers
