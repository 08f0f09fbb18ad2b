//! Integer plane geometry in millimetres (table frame: origin at a corner, X along the 3000 mm
//! side, Y along the 2000 mm side). Every predicate is exact (64-bit products) and
//! conservative: touching counts as intersecting.

/// A point of the table, in millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Point {
    /// X in mm.
    pub x: i32,
    /// Y in mm.
    pub y: i32,
}

impl Point {
    /// The point `(x, y)`.
    pub const fn new(x: i32, y: i32) -> Point {
        Point { x, y }
    }

    /// Squared distance to `other`, in mm².
    pub fn dist2(self, other: Point) -> i64 {
        let dx = i64::from(self.x) - i64::from(other.x);
        let dy = i64::from(self.y) - i64::from(other.y);
        dx * dx + dy * dy
    }

    /// Distance to `other`, in mm, rounded down (integer square root, no float).
    pub fn dist(self, other: Point) -> u32 {
        isqrt(self.dist2(other) as u64) as u32
    }
}

/// Integer square root (floor).
pub fn isqrt(v: u64) -> u64 {
    if v < 2 {
        return v;
    }
    // Newton from a power-of-two upper bound.
    let mut x = 1u64 << ((64 - v.leading_zeros()).div_ceil(2));
    loop {
        let y = (x + v / x) / 2;
        if y >= x {
            return x;
        }
        x = y;
    }
}

/// A straight segment between two points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Segment {
    /// One end.
    pub a: Point,
    /// The other end.
    pub b: Point,
}

impl Segment {
    /// The segment `a`–`b`.
    pub const fn new(a: Point, b: Point) -> Segment {
        Segment { a, b }
    }

    /// Whether the two segments share at least one point (crossing, touching or overlapping).
    pub fn intersects(&self, other: &Segment) -> bool {
        let (p1, p2, p3, p4) = (self.a, self.b, other.a, other.b);
        // Bounding-box reject first: most contour segments are far from the tested one.
        if p1.x.max(p2.x) < p3.x.min(p4.x)
            || p3.x.max(p4.x) < p1.x.min(p2.x)
            || p1.y.max(p2.y) < p3.y.min(p4.y)
            || p3.y.max(p4.y) < p1.y.min(p2.y)
        {
            return false;
        }
        let d1 = orient(p3, p4, p1);
        let d2 = orient(p3, p4, p2);
        let d3 = orient(p1, p2, p3);
        let d4 = orient(p1, p2, p4);
        if ((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))
        {
            return true;
        }
        // Collinear or touching cases: an end lies on the other segment (the bounding boxes
        // overlap, so collinear with the line means on the segment's box).
        (d1 == 0 && on_box(p3, p4, p1))
            || (d2 == 0 && on_box(p3, p4, p2))
            || (d3 == 0 && on_box(p1, p2, p3))
            || (d4 == 0 && on_box(p1, p2, p4))
    }

    /// Squared distance from `p` to the segment, in mm² (rounded down).
    pub fn dist2_to(&self, p: Point) -> i64 {
        let (ax, ay) = (i64::from(self.a.x), i64::from(self.a.y));
        let (bx, by) = (i64::from(self.b.x), i64::from(self.b.y));
        let (px, py) = (i64::from(p.x), i64::from(p.y));
        let (dx, dy) = (bx - ax, by - ay);
        let len2 = dx * dx + dy * dy;
        let t = (px - ax) * dx + (py - ay) * dy;
        if len2 == 0 || t <= 0 {
            return p.dist2(self.a);
        }
        if t >= len2 {
            return p.dist2(self.b);
        }
        // Perpendicular distance² = cross² / len².
        let cross = (px - ax) * dy - (py - ay) * dx;
        ((cross as i128 * cross as i128) / len2 as i128) as i64
    }

    /// Length in mm (rounded down).
    pub fn length(&self) -> u32 {
        self.a.dist(self.b)
    }
}

fn orient(a: Point, b: Point, c: Point) -> i64 {
    (i64::from(b.x) - i64::from(a.x)) * (i64::from(c.y) - i64::from(a.y))
        - (i64::from(b.y) - i64::from(a.y)) * (i64::from(c.x) - i64::from(a.x))
}

fn on_box(a: Point, b: Point, p: Point) -> bool {
    a.x.min(b.x) <= p.x && p.x <= a.x.max(b.x) && a.y.min(b.y) <= p.y && p.y <= a.y.max(b.y)
}

/// An axis-aligned rectangle, bounds included: `x0 <= x <= x1`, `y0 <= y <= y1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Rect {
    /// Lowest X.
    pub x0: i32,
    /// Lowest Y.
    pub y0: i32,
    /// Highest X.
    pub x1: i32,
    /// Highest Y.
    pub y1: i32,
}

impl Rect {
    /// The rectangle between two corners, in any order.
    pub const fn new(xa: i32, ya: i32, xb: i32, yb: i32) -> Rect {
        let (x0, x1) = if xa <= xb { (xa, xb) } else { (xb, xa) };
        let (y0, y1) = if ya <= yb { (ya, yb) } else { (yb, ya) };
        Rect { x0, y0, x1, y1 }
    }

    /// Grown by `r` on every side (square corners: a conservative Minkowski sum with a disc).
    pub const fn inflate(self, r: i32) -> Rect {
        Rect {
            x0: self.x0 - r,
            y0: self.y0 - r,
            x1: self.x1 + r,
            y1: self.y1 + r,
        }
    }

    /// Whether `p` is inside or on the border.
    pub const fn contains(&self, p: Point) -> bool {
        self.x0 <= p.x && p.x <= self.x1 && self.y0 <= p.y && p.y <= self.y1
    }

    /// The four contour segments, counter-clockwise from the lowest corner.
    pub const fn edges(&self) -> [Segment; 4] {
        let a = Point::new(self.x0, self.y0);
        let b = Point::new(self.x1, self.y0);
        let c = Point::new(self.x1, self.y1);
        let d = Point::new(self.x0, self.y1);
        [
            Segment::new(a, b),
            Segment::new(b, c),
            Segment::new(c, d),
            Segment::new(d, a),
        ]
    }

    /// Whether the segment crosses or touches the contour (the seed's test, edge by edge).
    pub fn segment_hits_contour(&self, s: &Segment) -> bool {
        // Reject on bounding boxes before the four edge tests.
        if s.a.x.max(s.b.x) < self.x0
            || s.a.x.min(s.b.x) > self.x1
            || s.a.y.max(s.b.y) < self.y0
            || s.a.y.min(s.b.y) > self.y1
        {
            return false;
        }
        self.edges().iter().any(|e| e.intersects(s))
    }
}

/// A disc: an opponent (centre and radius, mm).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Circle {
    /// Centre.
    pub centre: Point,
    /// Radius in mm.
    pub radius: i32,
}

impl Circle {
    /// The disc of `radius` around `centre`.
    pub const fn new(centre: Point, radius: i32) -> Circle {
        Circle { centre, radius }
    }

    /// Whether `p` is inside or on the circle.
    pub fn contains(&self, p: Point) -> bool {
        let r = i64::from(self.radius);
        self.centre.dist2(p) <= r * r
    }

    /// Whether the segment comes within the radius. Exact and division-free (the firmware
    /// calls it for every node the simplification tries): perpendicular distance² ≤ r²
    /// is tested as cross² ≤ r² × length².
    pub fn hits(&self, s: &Segment) -> bool {
        let r = i64::from(self.radius);
        let r2 = r * r;
        let (ax, ay) = (i64::from(s.a.x), i64::from(s.a.y));
        let (dx, dy) = (i64::from(s.b.x) - ax, i64::from(s.b.y) - ay);
        let (px, py) = (i64::from(self.centre.x) - ax, i64::from(self.centre.y) - ay);
        let len2 = dx * dx + dy * dy;
        let t = px * dx + py * dy;
        if len2 == 0 || t <= 0 {
            return self.centre.dist2(s.a) <= r2;
        }
        if t >= len2 {
            return self.centre.dist2(s.b) <= r2;
        }
        let cross = i128::from(px * dy - py * dx);
        cross * cross <= i128::from(r2) * i128::from(len2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_touching_and_apart() {
        let s = Segment::new(Point::new(0, 0), Point::new(10, 10));
        assert!(s.intersects(&Segment::new(Point::new(0, 10), Point::new(10, 0))));
        // Touching at an end counts.
        assert!(s.intersects(&Segment::new(Point::new(10, 10), Point::new(20, 0))));
        // Collinear overlap counts.
        assert!(s.intersects(&Segment::new(Point::new(5, 5), Point::new(20, 20))));
        // Collinear but apart does not.
        assert!(!s.intersects(&Segment::new(Point::new(11, 11), Point::new(20, 20))));
        // Parallel does not.
        assert!(!s.intersects(&Segment::new(Point::new(1, 0), Point::new(11, 10))));
    }

    #[test]
    fn distance_to_segment() {
        let s = Segment::new(Point::new(0, 0), Point::new(100, 0));
        assert_eq!(s.dist2_to(Point::new(50, 30)), 900);
        assert_eq!(s.dist2_to(Point::new(-30, 40)), 2500);
        assert_eq!(s.dist2_to(Point::new(103, 4)), 25);
        assert!(Circle::new(Point::new(50, 30), 30).hits(&s));
        assert!(!Circle::new(Point::new(50, 30), 29).hits(&s));
    }

    #[test]
    fn hits_agrees_with_the_distance() {
        let mut seed = 12345u64;
        let mut next = |m: i64| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 33) as i64 % m) as i32
        };
        for _ in 0..20_000 {
            let s = Segment::new(
                Point::new(next(3000), next(2000)),
                Point::new(next(3000), next(2000)),
            );
            let c = Circle::new(Point::new(next(3000), next(2000)), next(600));
            let r = i64::from(c.radius);
            // dist2_to rounds down, so it may say "within" for a distance just above r.
            let d2 = s.dist2_to(c.centre);
            if d2 != r * r {
                assert_eq!(c.hits(&s), d2 <= r * r, "{s:?} {c:?}");
            }
        }
    }

    #[test]
    fn isqrt_is_floor() {
        for v in [
            0u64,
            1,
            2,
            3,
            4,
            15,
            16,
            17,
            99,
            100,
            101,
            1 << 40,
            u64::MAX,
        ] {
            let r = isqrt(v);
            assert!(r * r <= v, "{v}");
            assert!((r + 1).checked_mul(r + 1).is_none_or(|s| s > v), "{v}");
        }
    }

    #[test]
    fn rect_contour_hit() {
        let r = Rect::new(100, 100, 200, 200);
        assert!(r.segment_hits_contour(&Segment::new(Point::new(0, 150), Point::new(300, 150))));
        assert!(!r.segment_hits_contour(&Segment::new(Point::new(0, 250), Point::new(300, 250))));
        // Entirely inside: crosses no edge (the planner never starts a segment inside a contour
        // without flagging an escape).
        assert!(!r.segment_hits_contour(&Segment::new(Point::new(120, 120), Point::new(180, 180))));
    }
}
