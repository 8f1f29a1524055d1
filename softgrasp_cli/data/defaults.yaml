# softgrasp defaults: the values a candidate file's `contact:` and `gravity:` start from.
# Any key a candidate file (or `--set`) gives replaces the value here.
# `softgrasp schema` shows them as the defaults of its fields (docs/input.md).
#
# The contact values are the paper's (stability-of-soft-finger-grasp-under-gravity).
contact:
  mu: 0.8          # friction coefficient
  f_max: 15.0      # N, largest normal force per finger (linf) or in total (l1)
  h_max: 0.001     # m, press depth beyond first touch (the pad's layer)
  stiffness: null  # N/m^3, k = K/h; without it no forces are reported, `press: force` is refused
  press: depth     # depth (press exactly h_max) | force (press until f_max; needs stiffness)
  gws: linf        # linf (eq. 7, per finger) | l1 (sum of normal forces)
  e_n: null        # m; when set, overrides every patch's computed e_n (the paper's Fig. 10)
  settle: false    # true: the object comes to rest between the pads before Q (docs/quality.md)
gravity: 9.81      # m/s^2
