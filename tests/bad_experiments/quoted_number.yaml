name: quoted-number
base:
  duration: "20"
