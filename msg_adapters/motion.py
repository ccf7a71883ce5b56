"""Motion targets (speed, yaw rate or road-wheel steer angle) -> steering-wheel angle and pedals.

No ROS imports. Used by msg_adapters.inputs for the conventions whose messages carry targets
rather than pedals: geometry_msgs/Twist (nav2), ackermann_msgs/AckermannDriveStamped
(F1TENTH), autoware_control_msgs/Control (Autoware). docs/NODE.md, "Motion commands".

Every quantity is a function of the controller state, the target and the measured forward
speed; the state advances by the step `h` it is given (never by wall time), so a replay that
feeds the same messages and the same measured speeds reproduces the same pedals bit for bit.

Speed controller (per step, v = measured forward speed, v_ref = speed reference):
  e = v_ref - v
  a = a_ff + kp e + ki I                 demanded acceleration, m/s^2
  throttle = a / drive_accel             (a > 0, clipped to 1)
  brake    = (-a - coast_band) / brake_decel   (a < -coast_band, clipped to 1): a demand
             smaller than the coast band is left to the rolling resistance and drag
  I += e h   unless the pedal in the error's direction is saturated (anti-windup by
             conditional integration); ki I is also bounded to -brake_decel..drive_accel.
  No reverse gear: a target below zero means stop. With v_ref = 0 and v < stop_speed the
  car is held with hold_brake and the integrator is cleared.
  v_ref: the target speed; where an acceleration limit is given (AckermannDrive.acceleration
  > 0, Autoware |acceleration| when defined) it ramps towards the target at that rate and
  a_ff = the ramp's slope.
Steering: road-wheel angle delta, rate-limited where a steering rate is given, times the
  steering ratio = steering-wheel angle, clamped to +-steering_wheel_lock. + = left for yaw
  rate, steer angle and steering-wheel angle.
  Twist: delta = atan(wheelbase * yaw_rate / max(v, low_speed)), the kinematic (Ackermann)
  inverse with a low-speed guard, plus a trim T that removes the steady yaw-rate error of the
  real car (understeer, steering-column compliance: ~16 % at 2 m/s^2 for the default car):
  T += k_yaw (yaw_rate - r) h with r the measured yaw rate, above low_speed only, |T| <= the
  road-wheel lock, frozen while the steering wheel is at its lock in the error's direction.
"""
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class VehicleGeometry:
    """What the inverse needs of the vehicle: wheelbase m, overall steering ratio
    (steering-wheel angle / road-wheel angle at small angles), steering-wheel lock rad."""

    wheelbase: float
    steering_ratio: float
    steering_wheel_lock: float

    def validate(self):
        for name in ('wheelbase', 'steering_ratio', 'steering_wheel_lock'):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f'vehicle geometry: {name} must be a finite value > 0, got {v!r}')

    @property
    def max_steer(self):
        """Road-wheel angle at the steering-wheel lock, rad."""
        return self.steering_wheel_lock / self.steering_ratio


@dataclass(frozen=True)
class SpeedGains:
    """Speed-controller settings, physical units (none depends on the step size)."""

    kp: float = 1.5            # 1/s: demanded acceleration per m/s of speed error
    ki: float = 0.4            # 1/s^2
    drive_accel: float = 3.0   # m/s^2 demanded at full throttle (pedal scale, not a limit)
    brake_decel: float = 8.0   # m/s^2 demanded at full brake
    coast_band: float = 0.3    # m/s^2: smaller decelerations are left to drag (no brake)
    stop_speed: float = 0.3    # m/s: below this with a zero target the car is held
    hold_brake: float = 0.3    # brake pedal that holds the car at a stop
    low_speed: float = 1.0     # m/s: speed floor of the Ackermann inverse
    k_yaw: float = 0.5         # -: yaw-rate trim, rad of road-wheel angle per rad of yaw error


@dataclass
class MotionTarget:
    """The newest accepted motion command. Either yaw_rate (twist) or steer (ackermann,
    autoware) is set. steer_rate, accel_limit > 0: limits (0 = none)."""

    speed: float = 0.0
    yaw_rate: float = None
    steer: float = 0.0
    steer_rate: float = 0.0
    accel_limit: float = 0.0


class MotionController:
    """Controller state (integrator, speed reference, road-wheel angle) and its step."""

    def __init__(self, geometry, gains=None):
        geometry.validate()
        self.geometry = geometry
        self.gains = gains or SpeedGains()
        self.reset()

    def reset(self):
        self.delta = 0.0           # road-wheel angle command, rad
        self.reset_speed()

    def reset_speed(self):
        """Clear the integrators (after a command timeout) and the speed reference."""
        self.integral = 0.0        # m (integral of the speed error)
        self.trim = 0.0            # rad, yaw-rate trim of the twist steering
        self.v_ref = None          # speed reference, m/s (None: start from the measured speed)

    def step(self, target, speed, yaw_rate, h):
        """(steering_wheel_angle rad, throttle 0..1, brake 0..1) for one step of h s at the
        measured forward speed `speed` m/s and yaw rate `yaw_rate` rad/s; advances the state by h."""
        g, geo = self.gains, self.geometry
        v = float(speed)
        # -- steering: road-wheel angle target, rate limit, ratio, lock
        lock = geo.max_steer
        if target.yaw_rate is not None:
            want = math.atan(geo.wheelbase * target.yaw_rate / max(v, g.low_speed)) + self.trim
        else:
            want = target.steer
        want = max(-lock, min(lock, want))
        if target.steer_rate > 0.0:
            limit = target.steer_rate * h
            self.delta += max(-limit, min(limit, want - self.delta))
        else:
            self.delta = want
        sw = max(-geo.steering_wheel_lock, min(geo.steering_wheel_lock,
                                               self.delta * geo.steering_ratio))
        if target.yaw_rate is not None and v > g.low_speed:
            err = target.yaw_rate - float(yaw_rate)
            if not (abs(sw) >= geo.steering_wheel_lock and err * sw > 0.0):
                self.trim = max(-lock, min(lock, self.trim + g.k_yaw * err * h))
        # -- speed reference (no reverse: a negative target stops the car)
        goal = max(0.0, target.speed)
        a_ff = 0.0                   # the feed-forward of a speed-reference ramp
        if self.v_ref is None:
            self.v_ref = v if target.accel_limit > 0.0 else goal
        if target.accel_limit > 0.0:
            limit = target.accel_limit * h
            diff = goal - self.v_ref
            if abs(diff) > limit:
                a_ff = math.copysign(target.accel_limit, diff)
            self.v_ref += max(-limit, min(limit, diff))
        else:
            self.v_ref = goal
        if self.v_ref <= 0.0 and v < g.stop_speed:
            self.integral = 0.0
            return sw, 0.0, g.hold_brake
        # -- PI with conditional integration
        e = self.v_ref - v
        a = a_ff + g.kp * e + g.ki * self.integral
        throttle = min(1.0, a / g.drive_accel) if a > 0.0 else 0.0
        brake = min(1.0, (-a - g.coast_band) / g.brake_decel) if a < -g.coast_band else 0.0
        saturated = (e > 0.0 and throttle >= 1.0) or (e < 0.0 and brake >= 1.0)
        if not saturated and g.ki > 0.0:
            self.integral = max(-g.brake_decel / g.ki, min(g.drive_accel / g.ki, self.integral + e * h))
        return sw, throttle, brake
