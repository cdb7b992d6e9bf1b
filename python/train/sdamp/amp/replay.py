"""Ring buffer of policy transitions (s_t, s_t+1, condition) for one discriminator."""

from __future__ import annotations

import torch


class TransitionReplay:
    """Fixed-capacity FIFO of policy transitions, allocated once in ``__init__``.

    Allocating here (not lazily during a rollout under ``torch.inference_mode``) keeps the tensors
    normal tensors that later take part in autograd-free copies without error.

    Shapes: states (capacity, feature_dim), next_states (capacity, feature_dim), cond (capacity, cond_dim).
    """

    def __init__(self, capacity: int, feature_dim: int, cond_dim: int, device: str = "cpu") -> None:
        if capacity <= 0:
            raise ValueError(f"amp replay capacity must be > 0, got {capacity}")
        self.capacity = int(capacity)
        self.device = device
        self.states = torch.zeros(self.capacity, feature_dim, device=device)
        self.next_states = torch.zeros(self.capacity, feature_dim, device=device)
        self.cond = torch.zeros(self.capacity, cond_dim, device=device)
        self.cursor = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def insert(self, states: torch.Tensor, next_states: torch.Tensor, cond: torch.Tensor) -> None:
        """Append a batch (B, ...) (B may be 0), overwriting the oldest entries when full."""
        n = states.shape[0]
        if n == 0:
            return
        if n > self.capacity:
            states, next_states, cond = states[-self.capacity:], next_states[-self.capacity:], cond[-self.capacity:]
            n = self.capacity
        idx = (self.cursor + torch.arange(n, device=self.device)) % self.capacity
        self.states[idx] = states.to(self.device)
        self.next_states[idx] = next_states.to(self.device)
        self.cond[idx] = cond.to(self.device)
        self.cursor = (self.cursor + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Draw n transitions uniformly with replacement. The buffer must not be empty."""
        if self.size == 0:
            raise RuntimeError("sampling from an empty replay buffer")
        idx = torch.randint(0, self.size, (n,), generator=generator, device=self.device)
        return self.states[idx], self.next_states[idx], self.cond[idx]

    def state_dict(self) -> dict:
        """Filled part of the buffer and the write cursor (for exact resume)."""
        return {
            "states": self.states[: self.size].clone(),
            "next_states": self.next_states[: self.size].clone(),
            "cond": self.cond[: self.size].clone(),
            "cursor": self.cursor,
            "size": self.size,
            "capacity": self.capacity,
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore from ``state_dict``; the capacity and dims must match."""
        if state["capacity"] != self.capacity:
            raise ValueError(f"replay capacity {state['capacity']} in checkpoint != configured {self.capacity}")
        size = int(state["size"])
        self.states[:size] = state["states"].to(self.device)
        self.next_states[:size] = state["next_states"].to(self.device)
        self.cond[:size] = state["cond"].to(self.device)
        self.cursor = int(state["cursor"])
        self.size = size
