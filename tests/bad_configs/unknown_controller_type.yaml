# unknown controller type
name: lqr
type: lqr
kp: 1.0
