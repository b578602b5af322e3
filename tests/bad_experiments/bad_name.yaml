name: Bad Name!
