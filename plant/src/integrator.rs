//! Fixed-step fourth-order Runge-Kutta with quaternion renormalisation.

use crate::state::{Derivative, State};

/// One classical RK4 step of length `h` (s) of `x' = f(x)`. The attitude quaternion is
/// renormalised at the end of the step, so it stays a unit quaternion (no gimbal lock, no
/// drift); the stages in between stay within `O(h)` of it and are used as they are.
#[inline]
pub fn rk4(x: &State, h: f64, f: impl Fn(&State) -> Derivative) -> State {
    let k1 = f(x);
    let k2 = f(&x.stage(&k1, h / 2.0));
    let k3 = f(&x.stage(&k2, h / 2.0));
    let k4 = f(&x.stage(&k3, h));
    let sum = k1.add(&k2.scale(2.0)).add(&k3.scale(2.0)).add(&k4);
    x.offset(&sum, h / 6.0)
}
