name: esc
base:
  terrain: ../../etc/passwd
