# idl
