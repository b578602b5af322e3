name: tab
base:
	duration: 2
