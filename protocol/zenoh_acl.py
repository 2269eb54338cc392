"""The router's access rules for a mission (Zenoh `access_control`), as data: who may put,
answer and declare liveliness on which keys. `zenoh_transport.build_config` inserts them."""

from __future__ import annotations

from typing import Any


def mission_acl(agents: list[str], sim: str = "sim") -> dict[str, Any]:
    """Access control for a router: everyone may subscribe, query and hold liveliness
    tokens on cloverleaf keys, but each agent may put only on its own plan and status keys
    and answer queries only for its own plan key (a late joiner cannot be handed a forged
    plan), and only the simulator may put states, target fixes and ticks — besides a target
    source `source-<id>` on its target's fixes and a detector `detector-<id>` on its
    detections; a `viewer` may only read. A liveliness token says "I am here": each agent
    may declare only its own (`alive/<id>`), the simulator only `alive/sim`, nobody else
    any, so no certificate can keep a dead agent in the team."""
    reading = ["declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query"]
    rules = [
        {"id": "read", "permission": "allow", "flows": ["ingress", "egress"], "messages": reading,
         "key_exprs": ["cloverleaf/**", "@/**"]},
        {"id": "deliver", "permission": "allow", "flows": ["egress"],
         "messages": ["put", "delete", "declare_queryable", "reply", "liveliness_token"],
         "key_exprs": ["cloverleaf/**", "@/**"]},
        {"id": "answer-admin", "permission": "allow", "flows": ["ingress"], "messages": ["declare_queryable", "reply"],
         "key_exprs": ["@/**"]},
        {"id": "sim-writes", "permission": "allow", "flows": ["ingress"], "messages": ["put"],
         "key_exprs": ["cloverleaf/*/state/*", "cloverleaf/*/target/*", "cloverleaf/*/tick"]},
        {"id": "sim-alive", "permission": "allow", "flows": ["ingress"], "messages": ["liveliness_token"],
         "key_exprs": ["cloverleaf/*/alive/sim"]},
    ]
    subjects = [{"id": sim, "cert_common_names": [sim]}]
    policies = [{"id": "sim", "rules": ["read", "deliver", "answer-admin", "sim-writes", "sim-alive"],
                 "subjects": [sim]}]
    for a in agents:
        if a == "viewer":  # `cloverleaf view`: subscribe-only, it may put nothing anywhere
            subjects.append({"id": a, "cert_common_names": [a]})
            policies.append({"id": a, "rules": ["read", "deliver"], "subjects": [a]})
            continue
        own = {"source": "target", "detector": "detection"}.get(a.split("-", 1)[0]) if "-" in a else None
        if own:  # a target source (source-<id>) or an image detector (detector-<id>): its target's key only
            subjects.append({"id": a, "cert_common_names": [a]})
            rules.append({"id": f"{a}-writes", "permission": "allow", "flows": ["ingress"], "messages": ["put"],
                          "key_exprs": [f"cloverleaf/*/{own}/{a.split('-', 1)[1]}"]})
            policies.append({"id": a, "rules": ["read", "deliver", f"{a}-writes"], "subjects": [a]})
            continue
        rules.append({"id": f"{a}-writes", "permission": "allow", "flows": ["ingress"], "messages": ["put"],
                      "key_exprs": [f"cloverleaf/*/plan/{a}", f"cloverleaf/*/status/{a}"]})
        rules.append({"id": f"{a}-answers", "permission": "allow", "flows": ["ingress"],
                      "messages": ["declare_queryable", "reply"], "key_exprs": [f"cloverleaf/*/plan/{a}"]})
        rules.append({"id": f"{a}-alive", "permission": "allow", "flows": ["ingress"],
                      "messages": ["liveliness_token"], "key_exprs": [f"cloverleaf/*/alive/{a}"]})
        subjects.append({"id": a, "cert_common_names": [a]})
        policies.append({"id": a, "rules": ["read", "deliver", "answer-admin", f"{a}-writes", f"{a}-answers",
                                            f"{a}-alive"], "subjects": [a]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}
