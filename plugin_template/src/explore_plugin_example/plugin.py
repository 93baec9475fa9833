"""The plugin module named by this distribution's ``explore`` entry point.

ExploreBench imports it and calls the registration hooks it implements; each ``register(...)``
call adds one component, checked for type and id, with this distribution recorded as its source.
The RND reward imports torch, so it is registered by import path (``lazy``): ``explore plugins``
lists it without importing torch.
"""

from core import hookimpl
from core.plugins import lazy
from explore_plugin_example.first_sight import FirstSightReward


@hookimpl
def explore_register_rewards(register):
    register(FirstSightReward)
    register(lazy("explore_plugin_example.rnd:RGBRandomNetworkDistillation", id="example-rgb-rnd"))
