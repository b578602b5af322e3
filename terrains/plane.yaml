# MuJoCo's infinite plane at z = 0: a different contact model from the heightfield (mostly 2 contact
# points per cylinder foot instead of the hfield's), kept for the ablation `contact-model`.
kind: plane
