"""``drillsense bench``: the kernel's speed measured side by side with scipy, batches, memory."""
