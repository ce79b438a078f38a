"""EKF localization from odometry increments and UWB ranges (ROS-free).

* :mod:`.odometry` — odometry increments, the inverse of the motion model.
* :mod:`.innovation` — range innovation and Mahalanobis gating, pure functions.
* :mod:`.ekf_localizer` — :class:`EkfLocalizer`, the stateful predict/update wrapper.
* :mod:`.fusion` — time ordering of odometry and range streams and the beacon table.
* :mod:`.settings` — the ``brm_localizer`` parameters, validated.
"""
