"""Controllers (PID-PBVS, IBVS, MPC, PPO) behind one interface. They see observations only."""
