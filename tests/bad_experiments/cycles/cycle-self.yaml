name: cycle-self
include: [cycle-self]
