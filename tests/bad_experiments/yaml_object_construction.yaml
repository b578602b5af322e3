name: obj
base: !!python/object/apply:os.system ["echo pwned"]
