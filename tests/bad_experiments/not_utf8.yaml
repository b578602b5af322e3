name: not-utf8
description: "ÿþ"
