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


RELAYED = tuple(dict.fromkeys(m for pair in ACTS.values() for flow in pair for m in flow))
"""Every kind of zenoh message a relay (another router) may carry."""


def relay_rule(user: str, keys: Keys) -> dict[str, Any]:
    """Another router of the deployment (:func:`router_user`) carries everything under the
    root both ways: each router applies the users' rules to its own clients, so what a relay
    brings was checked at its edge. A relay is known by its certificate's common name (its
    user name, a certificate only routers hold): on a link it opened itself a router learns
    the other's certificate, not a user name."""
    return {
        "id": f"{user}:relay",
        "messages": list(RELAYED),
        "flows": ["ingress", "egress"],
        "permission": "allow",
        "key_exprs": [keys.everything],
    }


def router_user(host: str) -> str:
    """A host's router: the bus user it authenticates as on another router, and the common
    name of its certificate."""
    return f"router.{host}"


def access_control(
    keys: Keys, users: dict[str, Grants] | None = None, relays: tuple[str, ...] = ()
) -> dict[str, Any]:
    """The ``access_control`` section of the router's zenoh config for the key root of
    ``keys``: enabled, default deny, a subject per user (by its authenticated user name), and
    one per relay (another router's user, :func:`relay_rule`)."""
    users = grants(keys) if users is None else users
    rules: list[dict[str, Any]] = []
    subjects, policies = [], []
    for relay in relays:
        rules.append(relay_rule(relay, keys))
        subjects.append({"id": relay, "cert_common_names": [relay]})
        policies.append({"id": relay, "rules": [f"{relay}:relay"], "subjects": [relay]})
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
