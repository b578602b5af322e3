name: incesc
include: [../../etc/passwd]
