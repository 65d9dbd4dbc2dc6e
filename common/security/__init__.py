"""Security of the bus: certificates and credentials (:mod:`.certs`), the access control
generated from :func:`common.keys.grants` (:mod:`.acl`), the zenoh configuration of a secure
router and client (:mod:`.zenoh_config`), and the router's log of what it refused
(:mod:`.denials`). docs/architecture.md, "Security"."""
