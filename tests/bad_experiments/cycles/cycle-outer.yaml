name: cycle-outer
description: includes a valid file that is part of no cycle, and a cycle
include: [plain, cycle-a]
