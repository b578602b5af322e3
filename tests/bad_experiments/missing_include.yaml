name: inc
include: [no-such-experiment]
