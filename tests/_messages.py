"""Sample protocol messages shared by the codec tests and the golden-file generator."""

import numpy as np

from cloverleaf.protocol.messages import PlanMsg, StateMsg, StatusMsg, TargetMsg, TickMsg


def samples():
    t = np.linspace(10.0, 30.0, 11)
    states = np.column_stack([np.linspace(-100, 100, 11), np.linspace(5, -5, 11), np.full(11, 15.0),
                              np.linspace(0, 3, 11)])
    controls = np.column_stack([np.linspace(-1, 1, 11), np.linspace(-0.5, 0.5, 11)])
    return {
        "plan": PlanMsg(sender="uav1", seq=7, t_s=10.0, cycle=5, round=1, t_nodes_s=t, states=states,
                        controls=controls, wind_ne_m_s=(0.0, 7.717), alt_m=91.44, camera=(2048.0, 1536.0, 2062.2, 0.0),
                        fallback=False),
        "state": StateMsg(sender="sim", seq=3, t_s=12.5, vehicle="uav2", state=np.array([1.0, -2.0, 20.0, 0.5]),
                          bank_rad=-0.2, wind_ne_m_s=(0.0, 0.0)),
        "target": TargetMsg(sender="sim", seq=4, t_s=12.5, target="tgt1", pos_ne_m=(100.0, 0.0),
                            vel_ne_m_s=(18.0, 0.0)),
        "tick": TickMsg(sender="sim", seq=9, t_s=14.0, cycle=7, final=False),
        "status": StatusMsg(sender="uav1", seq=11, t_s=14.0, state="final", replans=50, failed_solves=1, fallbacks=1,
                            dropped_messages=2, late_peer_plans=0, solve_ms=np.array([4.5, 5.0]),
                            iterations=np.array([10.0, 12.0]), note="ok"),
    }
