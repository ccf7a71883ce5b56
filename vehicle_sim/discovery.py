"""Who can reach the plant: the discovery default and the SROS2 checks (issue 17, defect 2;
docs/NODE.md, Security and exposure). No rclpy import: it runs before rclpy.init.

The plant takes commands (steering, pedals, ~/reset, ~/pause, command_timeout:=0 disables
the watchdog) from any participant it discovers. ROS 2 Jazzy's default discovery range is
SUBNET: any DDS peer on the LAN, domain 0. So the processes of this package that start a
participant (vehicle_sim_node, `vehicle-sim play`, the demo and benches) default to
LOCALHOST: only processes on this host can discover them. Opening up is a deliberate act:
- ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (or OFF, LOCALHOST, SYSTEM_DEFAULT): kept as set;
- ROS_STATIC_PEERS=host;host: those peers are contacted (whatever the range), the range
  stays LOCALHOST unless also set: exactly the peers named, not the subnet;
- ROS_LOCALHOST_ONLY=1 (deprecated; rcl honours it, LOCALHOST) and ROS_DISCOVERY_SERVER (a
  Fast DDS discovery server, which then decides) count as the user's choice too.
"""
import os

RANGE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
DEFAULT_RANGE = 'LOCALHOST'
_USER_CHOICES = ('ROS_DISCOVERY_SERVER',)


def apply_discovery_default(environ=None):
    """Set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST in `environ` (default os.environ, which
    rcl reads at rclpy.init) unless the user chose discovery; returns the one line that says
    what is in force (discovery range, domain, static peers, SROS2)."""
    env = os.environ if environ is None else environ
    if env.get(RANGE, '').strip():
        where = f'{env[RANGE]} (set by {RANGE})'
    elif env.get('ROS_LOCALHOST_ONLY', '').strip() == '1':
        where = 'LOCALHOST (set by ROS_LOCALHOST_ONLY=1, deprecated)'
    elif any(env.get(name, '').strip() for name in _USER_CHOICES):
        where = 'as configured by ' + ', '.join(n for n in _USER_CHOICES if env.get(n, '').strip())
    else:
        env[RANGE] = DEFAULT_RANGE
        where = (f'{DEFAULT_RANGE} (vehicle_sim default: this host only; '
                 f'{RANGE}=SUBNET opens it to the LAN)')
    peers = env.get('ROS_STATIC_PEERS', '').strip()
    return (f'discovery: {where}, ROS_DOMAIN_ID {env.get("ROS_DOMAIN_ID", "").strip() or "0"}, '
            f'static peers {peers or "none"}; {security_summary(env)}')


def security_requested(environ=None):
    env = os.environ if environ is None else environ
    return env.get('ROS_SECURITY_ENABLE', '').strip().lower() == 'true'


def security_summary(environ=None):
    env = os.environ if environ is None else environ
    if not security_requested(env):
        return 'SROS2 security off (ROS_SECURITY_ENABLE not true)'
    return (f"SROS2 security on: strategy {env.get('ROS_SECURITY_STRATEGY', '').strip() or 'Permissive'}, "
            f"keystore {env.get('ROS_SECURITY_KEYSTORE', '').strip() or '(ROS_SECURITY_KEYSTORE unset)'}")


def security_failure(exc, environ=None):
    """One line when `exc` (from rclpy.init or the node's creation) is a security failure
    while SROS2 was requested, else None. The PyPI wheels' Fast DDS has no security plugins:
    rmw_fastrtps then refuses the participant ("This Fast DDS version doesn't have the
    security libraries") -- the plant never runs unsecured when security was asked for."""
    if not security_requested(environ):
        return None
    text = ' '.join(str(exc).split())
    if 'security' not in text.lower() and 'enclave' not in text.lower():
        return None
    reason = text.split(', at /')[0]            # drop rcl's source locations
    hint = (' (the middleware was built without the DDS security plugins, as the PyPI wheels '
            'are: use a ROS 2 install whose Fast DDS has them)'
            if "doesn't have the security libraries" in text else '')
    return (f'SROS2 security requested ({security_summary(environ)[len("SROS2 security on: "):]}) '
            f'but not possible: {reason}{hint}; see docs/NODE.md, Security and exposure')
