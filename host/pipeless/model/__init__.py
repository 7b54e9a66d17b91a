"""The shared model below every stage: what planning, control, vision, stations and the
simulator all talk about, so that none of them imports another for a type.

    plant.py       Plant, Station, AgvSpec, Limits, PlanningView; load_plant (validated)
    plant_check.py the plant file's schema (a stations driver checks its own block)
    yamlcheck.py   located YAML errors ("file:line:col: what was expected")
    pose.py        Pose, the one pose type
    create.py      the robots' wheelbase (the firmware's), the hand-over tolerance, dock attempts
    clock.py       Clock, SimClock, WallClock (injected time); plant time of a scaled world
    plant_clock.py the clock file a time-scaled world shares with its other processes
    timebase.py    the planning grids and ticks(seconds, grid)
    camera.py      the plant file's camera section
    resources.py   files the package ships (messages.yaml, the default plant, the sim
                   camera, the firmware libraries)
"""
