"""gear_modal_ros: parametric-resonance monitor for gear stages.

The numerical core (model, stiffness, hill, basis, continuation, response, floquet) imports no
ROS module; the ROS node and the bag/Rerun adapters are thin layers on top of it.
"""
__version__ = '0.1.0'
