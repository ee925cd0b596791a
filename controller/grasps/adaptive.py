"""Shape-adaptive grasp with the distal adjustment: two-point then three-point contact
(Sec. 3, Fig. 10b, 16-17)."""

from __future__ import annotations

import math

from controller.detectors import ProximalContactDetector, StallDetector
from controller.force_map import PARALLEL_THETA4_RAD
from controller.grasps.hold import Hold, Slow
from controller.plans import (
    TIPS,
    AxisTarget,
    Context,
    GraspRequest,
    Joints,
    Plan,
    PlanStep,
    track,
)
from controller.state_machine import Event
from sim.model.kinematics import KinematicsError, theta2_from_theta1


class AdaptiveGrasp(Plan):
    """Shape-adaptive grasp: close until the proximal phalanges touch (motor 1's current rises
    above free motion by the springs' share while still moving), on to a stall at the limit
    (two-point contact), then turn each fingertip inward until it stalls on the object
    (three-point contact). The requested force is the distal (third) contact force, set through
    tau3 = k3 f3 once the distal contact fixes k3."""

    name = "grasp-adaptive"
    phase = "closing"
    SETTLE_S = 0.1  # free-motion current is learned after the start-up transient

    def __init__(self, ctx: Context, request: GraspRequest) -> None:
        self.ctx, self.request = ctx, request
        t = ctx.tuning
        self.stall = StallDetector(t.stall)
        self.proximal = ProximalContactDetector(t.proximal, t.stall.stall_velocity_threshold_rad_s)
        self.tip_stalls = [StallDetector(t.stall) for _ in TIPS]
        self.started_s: float | None = None
        self.free_current_a: float | None = None
        self.contact_theta1: float | None = None
        self.tips_done: list[bool] = [False, False]
        self.touched: list[bool] = [False, False]  # a tip stalled on the object, not its stop
        self.tip_limits = [
            ctx.force_map.distal_current_a(request.force_n, ctx.geometry.l_ki_m / 2)
        ] * 2
        self.hold: Hold | None = None
        self.estimate = ""
        fm, force = ctx.force_map, request.force_n
        # both springs' share of motor 1's current, and the closing limit that can twist them
        self.spring_share = Slow(lambda t1, t3: 2.0 * fm.spring_share_a(t1))
        self.pad = Slow(
            lambda t1, t3: fm.pad_current_a(force, t1, t3) + 2.0 * fm.spring_share_a(t1)
        )

    def close_limit_a(self, j: Joints) -> float:
        return self.pad(j.angle_rad[0], j.angle_rad[1])

    def step(self, j: Joints) -> PlanStep:
        if self.started_s is None:
            self.started_s = j.now_s
        limit = self.close_limit_a(j)
        if self.phase in ("closing", "proximal contact"):
            return self._close(j, limit)
        return self._distal(j, limit)

    def _hold_tips(self, j: Joints) -> list[AxisTarget]:
        t = self.ctx.tuning
        return [
            track(
                j,
                a,
                j.angle_rad[a],
                t.tip_speed_rad_s,
                t.tip_current_limit_a,
                t.position_gain_per_s,
            )
            for a in TIPS
        ]

    def _close(self, j: Joints, limit: float) -> PlanStep:
        tips = self._hold_tips(j)
        targets = (AxisTarget(self.request.speed_rad_s, limit), tips[0], tips[1])
        assert self.started_s is not None
        elapsed = j.now_s - self.started_s
        if self.phase == "closing" and elapsed >= self.SETTLE_S:
            self._learn_free_current(j)
            if self.proximal.update(
                j.now_s,
                j.speed_rad_s[0],
                j.current_a[0],
                self.free_current_a or 0.0,
                self.spring_share(j.angle_rad[0], 0.0),
            ):
                self.phase = "proximal contact"
                self.contact_theta1 = j.angle_rad[0]
        if self.stall.update(j.now_s, j.speed_rad_s[0], j.current_a[0], limit):
            if self.contact_theta1 is None:
                return self._fingertip_stall(j, targets)
            self.phase = "distal adjustment"
        elif j.angle_rad[0] >= self.ctx.geometry.theta1_max_rad - self.ctx.tuning.closed_margin_rad:
            return PlanStep(targets, Event.GRASP_FAILED, "no object: the fingers closed")
        return PlanStep(targets)

    def _learn_free_current(self, j: Joints) -> None:
        current = abs(j.current_a[0])
        if self.free_current_a is None:
            self.free_current_a = current
        else:  # a slow average: contact must not drag the baseline up with it
            self.free_current_a += 0.02 * (current - self.free_current_a)

    def _fingertip_stall(
        self, j: Joints, targets: tuple[AxisTarget, AxisTarget, AxisTarget]
    ) -> PlanStep:
        """No proximal contact before the stall: the fingertips touched first."""
        t = self.ctx.tuning
        tips = (j.angle_rad[1], j.angle_rad[2])
        self.hold = Hold(self.ctx, self.request, tips, (t.tip_current_limit_a,) * 2, 0.0, j.width_m)
        return PlanStep(
            targets,
            Event.GRASPED,
            f"fingertip contact (no proximal contact) at {j.width_m * 1e3:.1f} mm",
        )

    def _distal(self, j: Joints, limit: float) -> PlanStep:
        t, geom = self.ctx.tuning, self.ctx.geometry
        close = AxisTarget(self.request.speed_rad_s, limit)
        tips = []
        for i, axis in enumerate(TIPS):
            at_stop = j.angle_rad[axis] >= geom.theta3_max_rad - t.closed_margin_rad
            if not self.tips_done[i]:
                stalled = self.tip_stalls[i].update(
                    j.now_s, j.speed_rad_s[axis], j.current_a[axis], self.tip_limits[i]
                )
                self.tips_done[i] = at_stop or stalled
                self.touched[i] = stalled and not at_stop
            tips.append(AxisTarget(t.tip_speed_rad_s * 0.5, self.tip_limits[i]))
        targets = (close, tips[0], tips[1])
        if not all(self.tips_done):
            return PlanStep(targets)
        self._set_distal_limits(j)
        self.hold = Hold(
            self.ctx,
            self.request,
            (j.angle_rad[1], j.angle_rad[2]),
            (self.tip_limits[0], self.tip_limits[1]),
            t.tip_speed_rad_s * 0.5,
            j.width_m,
        )
        if all(self.touched):
            return PlanStep(targets, Event.GRASPED, f"three-point contact; {self.estimate}")
        return PlanStep(targets, Event.GRASPED,
                        "two-point contact: a distal phalanx reached its stop before the object; "
                        f"{self.estimate}")  # fmt: skip

    def _set_distal_limits(self, j: Joints) -> None:
        """Now the object is the circle tangent to the three phalanx lines: k3 is known."""
        geom, fm = self.ctx.geometry, self.ctx.force_map
        assert self.contact_theta1 is not None
        theta2 = float(theta2_from_theta1(geom, self.contact_theta1, PARALLEL_THETA4_RAD))
        theta4 = estimate_theta4(self.ctx, j.angle_rad[0], theta2)
        parts = [f"theta4 ~ {math.degrees(theta4):.1f} deg"]
        for i, axis in enumerate(TIPS):
            circle = fm.three_line_circle(j.angle_rad[0], theta2, j.angle_rad[axis], theta4)
            if 0.0 < circle.k3_m <= geom.l_ki_m:
                self.tip_limits[i] = fm.distal_current_a(self.request.force_n, circle.k3_m)
            parts.append(
                f"{axis.name.lower()}: r ~ {circle.radius_m * 1e3:.1f} mm, "
                f"k3 ~ {circle.k3_m * 1e3:.1f} mm"
            )
        self.estimate = "; ".join(parts)


def estimate_theta4(ctx: Context, theta1: float, theta2: float) -> float:
    """theta4 from theta1 with theta2 blocked by the object (bisection on the four-bar)."""
    geom = ctx.geometry
    lo, hi = geom.theta4_min_rad, geom.theta4_max_rad

    def gap(t4: float) -> float:
        return float(theta2_from_theta1(geom, theta1, t4)) - theta2

    try:
        g_lo = gap(lo)
        if g_lo * gap(hi) > 0:
            return lo if abs(g_lo) < abs(gap(hi)) else hi
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if gap(mid) * g_lo > 0:
                lo, g_lo = mid, gap(mid)
            else:
                hi = mid
    except KinematicsError:
        return geom.theta4_min_rad
    return 0.5 * (lo + hi)
