# A parameter as name plus YAML/JSON text of its value.
string name
string value_json
