a: 1
b: -3
c: 1.5e300
d: [x, y]
e: {f: g}
? [k1, k2]
: complex key
