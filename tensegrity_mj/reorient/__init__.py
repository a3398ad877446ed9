"""Re-orientation on the ground (paper Sec. III-C to III-E, Sec. IV-B).

After a crash the vehicle rests on one of its 20 faces and rolls, face by face, onto a takeoff
face (4 or 9). The chain, one module a step:

- :mod:`.vehicle`      rigid-body model for re-orientation (mass, inertia, CoM, propellers)
- :mod:`.rotation`     rotation geometry of every ordered neighbour pair (axis, angle, point, J_r)
- :mod:`.feasibility`  Eqs. force_eq_edge .. thrustrange as SOCPs, thrust margin, per-pair payload
- :mod:`.routes`       connection graph, shortest routes to the takeoff faces, Fig. 9-like figure
- :mod:`.payload`      payload capacity with and without the zero-thrust-sum constraint
- :mod:`.reference`    two-piece constant-acceleration reference (Eq. AngAccValue)
- :mod:`.tracking`     tracking controller (desired angular acceleration, torque command)
- :mod:`.mixer`        QP thrust mixer (Eqs. thrustMappingFeasible / thrustMappingInfeasible),
                       baselines
- :mod:`.converters`   Fig. 10-like comparison of the three torque-to-thrust converters
- :mod:`.env`          the MuJoCo plant (physics) and the dm_env task that drives it: start pose,
                       one action a control step, push, rest check, end of an episode
- :mod:`.closed_loop`  the paper's controller as a policy (finite-state machine, tracking, mixer)
                       and the one episode loop with its observers (trace, video)

``tensegrity-mj plan`` and ``tensegrity-mj reorient`` are in :mod:`tensegrity_mj.cli.reorient`.
"""
