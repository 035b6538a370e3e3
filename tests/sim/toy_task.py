"""A toy task, whole in this one record: Lift, but its generated demos move the cube up to 10 cm
(Lift's: 5 cm). The worked example of docs/extending.md."""

from umigen.sim.spec import Generation, SceneObject, TaskSpec, register_task

LIFT_WIDE = register_task(
    TaskSpec(
        "LiftWide",
        horizon=150,
        workspace=((-0.45, -0.45, 0.805), (0.45, 0.45, 1.5)),
        objects=(SceneObject("cube", "cube_main", "free", "cube_joint0"),),
        env_class="robosuite.environments.manipulation.lift:Lift",
        expert="umigen.sim.experts.lift:lift_expert",
        generation=Generation("cube", 0.10, "umigen.sim.generation_specs:lift_parts"),
    )
)
