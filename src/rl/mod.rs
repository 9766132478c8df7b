//! DDPG: replay buffer, exploration noise, agent.
