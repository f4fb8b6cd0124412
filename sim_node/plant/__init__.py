"""The quadrotor plant model: Eq. 5 dynamics, Eq. 42 disturbances, RK4, plant parameters (pure)."""
