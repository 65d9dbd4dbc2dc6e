"""The router's access control, generated from :func:`common.keys.grants`: default deny, and
each bus user allowed exactly what its grants list.

Each kind of act becomes the zenoh messages it takes, in the flow the router sees them
(ingress: from that user; egress: to that user). A querier is also told of the queryables
it may query, a watcher of the tokens, and everyone of the subscriptions that exist
(:func:`discovery_rule`), so that nothing a user is allowed to do is filtered out on its
own side.
"""

from __future__ import annotations

from typing import Any

from common.keys import Grants, Keys, grants

ACTS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "puts": (("put",), ()),
    "subscribes": (("declare_subscriber",), ("put",)),
    "queryables": (("declare_queryable", "reply"), ("query",)),
    "queries": (("query",), ("reply", "declare_queryable")),
    "tokens": (("liveliness_token",), ()),
    "watches": (
        ("declare_liveliness_subscriber", "liveliness_query"),
        ("liveliness_token", "reply"),
    ),
}
"""Per field of :class:`~common.keys.Grants`: the zenoh messages allowed (ingress, egress)."""


def user_rules(user: str, grant: Grants) -> list[dict[str, Any]]:
    """The allow rules of one user, one per act and flow that has keys."""
    rules: list[dict[str, Any]] = []
    for act, (ingress, egress) in ACTS.items():
        keys = sorted(set(getattr(grant, act)))
        for flow, messages in (("ingress", ingress), ("egress", egress)):
            if keys and messages:
                rules.append(
                    {
                        "id": f"{user}:{act}:{flow}",
                        "messages": list(messages),
                        "flows": [flow],
                        "permission": "allow",
                        "key_exprs": keys,
                    }
                )
    return rules


def discovery_rule(user: str, keys: Keys) -> dict[str, Any]:
    """Every user learns which subscriptions exist under the root: a publisher's session
    sends only where it knows of a subscriber, and the recorder's ``<root>/**`` is included
    in no publisher's keys."""
    return {
        "id": f"{user}:discover:egress",
        "messages": ["declare_subscriber"],
        "flows": ["egress"],
        "permission": "allow",
        "key_exprs": [keys.everything],
    }


def access_control(keys: Keys, users: dict[str, Grants] | None = None) -> dict[str, Any]:
    """The ``access_control`` section of the router's zenoh config for the key root of
    ``keys``: enabled, default deny, a subject per user (by its authenticated user name)."""
    users = grants(keys) if users is None else users
    rules: list[dict[str, Any]] = []
    subjects, policies = [], []
    for user, grant in users.items():
        own = [*user_rules(user, grant), discovery_rule(user, keys)]
        rules += own
        subjects.append({"id": user, "usernames": [user]})
        policies.append({"id": user, "rules": [r["id"] for r in own], "subjects": [user]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }
