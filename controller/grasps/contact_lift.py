"""Environmental-contact grasp of thin objects on a table (Sec. 5.2, Eq. 25-37, Fig. 18-21)."""

from __future__ import annotations

import math
from dataclasses import replace

from controller.detectors import StallDetector
from controller.grasps.hold import Hold
from controller.grasps.parallel import ParallelGrasp
from controller.plans import (
    Context,
    GraspRequest,
    Joints,
    Plan,
    PlanStep,
)
from controller.state_machine import Event
from sim.model.contact_lift import lift_rates
from sim.model.kinematics import KinematicsError


class ContactLift(Plan):
    """Environmental-contact grasp (Sec. 5.2): a parallel pinch with the fingertips on the
    table, then, while the arm lifts at z', close at the rate that keeps K's x fixed (the
    kinematics' truth; Eq. 37 as printed is wrong, see sim/model/contact_lift.py) times a
    margin, under the pinch's current limit, until the springs are back on their stoppers:
    the fingers move while the springs unwind and stall again once they are home."""

    name = "contact-lift"
    phase = "pinching"

    def __init__(
        self, ctx: Context, request: GraspRequest, z_speed_m_s: float, tips_rad: tuple[float, float]
    ) -> None:
        self.ctx, self.request, self.z_speed = ctx, request, z_speed_m_s
        self.pinch = ParallelGrasp(
            ctx, replace(request, eps_inner_m=math.inf, eps_outer_m=math.inf), tips_rad
        )
        self.stall = StallDetector(ctx.tuning.stall)
        self.lift_start: tuple[float, float] | None = None  # (time, theta1)
        self.moved = False
        self.hold: Hold | None = None

    def closing_rate_rad_s(self, theta1: float) -> float:
        """The largest rate the model asks over the unknown theta4, times the margin."""
        geom = self.ctx.geometry
        worst = 0.0
        for i in range(10):
            t4 = geom.theta4_min_rad + (geom.theta4_max_rad - geom.theta4_min_rad) * i / 9
            try:
                worst = max(worst, lift_rates(geom, theta1, t4).theta1_rad_per_m)
            except (KinematicsError, ValueError):
                continue
        return worst * self.z_speed * self.ctx.tuning.lift_margin

    def step(self, j: Joints) -> PlanStep:
        if self.lift_start is None:
            step = self.pinch.step(j)
            if step.event is Event.GRASPED:
                self.lift_start = (j.now_s, j.angle_rad[0])
                self.phase = "lifting"
                return PlanStep(step.targets)
            return step
        return self._lift(j)

    def _lift(self, j: Joints) -> PlanStep:
        t = self.ctx.tuning
        assert self.lift_start is not None
        rate = max(self.closing_rate_rad_s(j.angle_rad[0]), t.stall.stall_velocity_threshold_rad_s)
        # While the springs unwind the fingertips would open: theta1 must follow the rate, so
        # the limit is raised above the pinch's (whose statics assume the spring at rest).
        # Not above the rated current: held for seconds, more trips the drive's I2t monitor.
        pinch = self.pinch.limit_a(j)
        rated = self.ctx.force_map.close.rated_current_a
        limit = max(pinch, min(pinch * t.lift_current_factor, rated))
        targets = self.pinch.targets(j, limit, rate)
        if j.angle_rad[0] - self.lift_start[1] > t.position_tolerance_rad:
            self.moved = True
        stalled = self.stall.update(j.now_s, j.speed_rad_s[0], j.current_a[0], limit)
        lifted_far = (j.now_s - self.lift_start[0]) * self.z_speed >= t.lift_max_travel_m
        if (self.moved and stalled) or lifted_far:
            self.hold = Hold(
                self.ctx,
                self.request,
                self.pinch.tips,
                (t.tip_current_limit_a,) * 2,
                0.0,
                j.width_m,
            )
            why = "springs back on their stoppers" if self.moved else "lift travel done"
            return PlanStep(targets, Event.GRASPED, f"lifted off the table ({why})")
        if j.angle_rad[0] >= self.ctx.geometry.theta1_max_rad - t.closed_margin_rad:
            return PlanStep(targets, Event.GRASP_FAILED, "lost the object while lifting")
        return PlanStep(targets)
