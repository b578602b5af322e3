name: cycle-b
include: [cycle-a]
