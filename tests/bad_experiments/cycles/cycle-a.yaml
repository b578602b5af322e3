name: cycle-a
include: [cycle-b]
