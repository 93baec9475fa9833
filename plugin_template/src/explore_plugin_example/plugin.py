"""The plugin module named by this distribution's ``explore`` entry point.

ExploreBench imports it and calls the registration hooks it implements; each ``register(...)``
call adds one component, checked for type and id, with this distribution recorded as its source.
"""

from core import hookimpl
from explore_plugin_example.first_sight import FirstSightReward


@hookimpl
def explore_register_rewards(register):
    register(FirstSightReward)
