name: multi
---
name: other
