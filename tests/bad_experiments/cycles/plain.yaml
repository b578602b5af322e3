name: plain
description: "[/red] a valid experiment whose description is not rich markup [bold]"
base: {duration: 0.4, stats_start: 0.2}
