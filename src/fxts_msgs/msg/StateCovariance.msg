# The covariance of fxts_estimator's estimate on segway/state_estimate, published on
# segway/state_estimate_covariance with every estimate a reading corrected (once per sensor period).
# A companion topic rather than a field of SegwayState: SegwayState's layout (its users, the bags
# recorded so far) stays as it is, and the 10 kHz estimate does not carry 16 numbers per step.

std_msgs/Header header     # stamp: the time of the estimate (as its SegwayState's)
uint64 step                # the SegwayState step of that estimate
float64[16] covariance     # row-major 4x4 over [p m, v m/s, theta rad, omega rad/s] (SI units squared)
