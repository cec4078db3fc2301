# Cost-curve prototype of issue 19 (calibration): where do candidate costs peak along roll, pitch and yaw of
# T * dT about the reference on PJLab and KITTI? Prints, per variant, the argmax (deg) of each (frame, axis)
# curve over -5 ... +5 deg in 0.5 deg steps and the mean |argmax|. MI: laser intensity (rank-normalised) vs
# grey level; Levinson & Thrun 2013: per-ring range jumps vs an exp-decay inverse distance transform of edges.
#   /usr/bin/python3 benchmarks/accuracy/calib_cost_curves.py
#   /usr/bin/python3 benchmarks/accuracy/calib_cost_curves.py grid3d kitti 000001 -3,3,3
# grid3d: the 3-D rotation grid (+-5 deg, 0.5 deg, T * dT about the start T_ref * dT(roll,pitch,yaw)) of the
# committed mi score (32 bins, sigma 1, Miller-Madow, <= 25 m) and of 2 MI / (H_laser + H_grey): where each
# peaks and with how many points in view, beside the reference.
import os, sys, numpy as np, cv2, open3d as o3d

D = os.path.join(os.path.dirname(os.path.abspath(__file__)), '../../../shared/data')

def rd_calib_pjlab(p):
    L = {l.split(':')[0]: np.array(l.split(':')[1].split(), float) for l in open(p) if ':' in l}
    K = L['K'].reshape(3, 3); T = np.eye(4); T[:3, :] = L['T'].reshape(3, 4)
    return K, L['D'], T

def rd_calib_kitti(p):
    L = {l.split(':')[0]: np.array(l.split(':')[1].split(), float) for l in open(p) if ':' in l}
    P2 = L['P2'].reshape(3, 4); R0 = np.eye(4); R0[:3, :3] = L['R0_rect'].reshape(3, 3)
    Tr = np.eye(4); Tr[:3, :] = L['Tr_velo_to_cam'].reshape(3, 4)
    K = P2[:, :3]; A = np.eye(4); A[:3, 3] = np.linalg.solve(K, P2[:, 3])
    return K, A @ R0 @ Tr

def load(setname, n):
    if setname == 'pjlab':
        K, dist, T = rd_calib_pjlab(f'{D}/pjlab_lidar_camera_calib/{n}/calib.txt')
        img = cv2.imread(f'{D}/pjlab_lidar_camera_calib/{n}/calib.jpg')
        img = cv2.undistort(img, K, dist)
        pc = o3d.t.io.read_point_cloud(f'{D}/pjlab_lidar_camera_calib/{n}/calib.pcd')
        P = pc.point.positions.numpy().astype(float); I = pc.point.intensity.numpy()[:, 0].astype(float)
        ring = pc.point.ring.numpy()[:, 0].astype(int)
    else:
        K, T = rd_calib_kitti(f'{D}/kitti_object_velodyne_camera/calib/{n}.txt')
        img = cv2.imread(f'{D}/kitti_object_velodyne_camera/image_2/{n}.png')
        a = np.fromfile(f'{D}/kitti_object_velodyne_camera/velodyne/{n}.bin', np.float32).reshape(-1, 4)
        P = a[:, :3].astype(float); I = a[:, 3].astype(float)
        az = np.arctan2(P[:, 1], P[:, 0])
        newl = np.r_[0, ((az[:-1] < 0) & (az[1:] >= 0)).astype(int)]
        ring = np.cumsum(newl)
    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    return K, T, grey, P, I, ring

def rot(rx, ry, rz):
    rx, ry, rz = np.radians([rx, ry, rz])
    Rx = np.array([[1, 0, 0], [0, np.cos(rx), -np.sin(rx)], [0, np.sin(rx), np.cos(rx)]])
    Ry = np.array([[np.cos(ry), 0, np.sin(ry)], [0, 1, 0], [-np.sin(ry), 0, np.cos(ry)]])
    Rz = np.array([[np.cos(rz), -np.sin(rz), 0], [np.sin(rz), np.cos(rz), 0], [0, 0, 1]])
    M = np.eye(4); M[:3, :3] = Rz @ Ry @ Rx
    return M

def project(K, T, P, h, w):
    pc = P @ T[:3, :3].T + T[:3, 3]
    ok = pc[:, 2] > 1.0
    uv = (pc @ K.T); uv = uv[:, :2] / uv[:, 2:3]
    ok &= (uv[:, 0] >= 0) & (uv[:, 0] < w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] < h - 1)
    return uv, ok

def mi(x, y, bins=32, sigma=1.0):
    H, _, _ = np.histogram2d(x, y, bins=bins, range=[[0, 256], [0, 256]])
    H = cv2.GaussianBlur(H.astype(np.float32), (0, 0), sigma).astype(float)
    p = H / H.sum(); px = p.sum(1); py = p.sum(0)
    e = lambda q: -np.sum(q[q > 0] * np.log(q[q > 0]))
    return e(px) + e(py) - e(p)

def levinson_image(grey, gamma=0.98, alpha=1/3.):
    g = grey.astype(np.float32)
    E = np.zeros_like(g)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx or dy:
                E = np.maximum(E, np.abs(g - np.roll(np.roll(g, dy, 0), dx, 1)))
    Dm = E.copy(); k = np.ones((3, 3), np.uint8)
    for _ in range(150):
        Dm = np.maximum(Dm, gamma * cv2.dilate(Dm, k))
    return alpha * E + (1 - alpha) * Dm

def levinson_points(P, ring, min_jump=0.3):
    r = np.linalg.norm(P, axis=1); w = np.zeros(len(P))
    for q in np.unique(ring):
        idx = np.nonzero(ring == q)[0]
        if len(idx) < 3: continue
        az = np.arctan2(P[idx, 1], P[idx, 0]); o = idx[np.argsort(-az if False else az, kind='stable')]
        rr = r[o]
        prev = np.r_[rr[0], rr[:-1]]; nxt = np.r_[rr[1:], rr[-1]]
        d = np.maximum(np.maximum(prev - rr, nxt - rr), 0)
        w[o] = d
    keep = w > min_jump
    return P[keep], np.sqrt(w[keep])

def grey_norm_intensity(I):
    # rank-normalise the laser intensity to 0..255 (histogram equalisation) so both sets bin alike
    o = np.argsort(I, kind='stable'); q = np.empty(len(I)); q[o] = np.arange(len(I))
    return q * 255.0 / max(1, len(I) - 1)

def nmi(x, y, bins=32, sigma=1.0):
    H, _, _ = np.histogram2d(x, y, bins=bins, range=[[0, 256], [0, 256]])
    H = cv2.GaussianBlur(H.astype(np.float32), (0, 0), sigma).astype(float)
    p = H / H.sum(); px = p.sum(1); py = p.sum(0)
    e = lambda q: -np.sum(q[q > 0] * np.log(q[q > 0]))
    return (e(px) + e(py)) / e(p)

SETS = [('pjlab', '1'), ('pjlab', '2'), ('kitti', '000000'), ('kitti', '000001')]
ANGLES = np.arange(-5, 5.01, 0.5)

def report(name, errs):
    print(f'{name:28s}', ' '.join(f'{e:+.1f}' for e in errs), ' mean|argmax| %.2f' % np.mean(np.abs(errs)))

def run_mi(data, name, fn, maxrange=1e9, blur=0, margin_deg=0):
    errs = []
    for k in SETS:
        K, T, grey, P, I, ring = data[k]
        h, w = grey.shape
        g0 = cv2.GaussianBlur(grey, (0, 0), blur) if blur else grey
        m = np.linalg.norm(P, axis=1) < maxrange
        Pm, Im = P[m], I[m]
        if margin_deg:  # hold the point set: only points well inside the image at the reference
            mg = K[0, 0] * np.tan(np.radians(margin_deg))
            uv, ok = project(K, T, Pm, h, w)
            ok &= (uv[:, 0] > mg) & (uv[:, 0] < w - mg) & (uv[:, 1] > mg) & (uv[:, 1] < h - mg)
            Pm, Im = Pm[ok], Im[ok]
        In = grey_norm_intensity(Im)
        for ax in range(3):
            vals = []
            for a in ANGLES:
                d = [0, 0, 0]; d[ax] = a
                uv, ok = project(K, T @ rot(*d), Pm, h, w)
                g = g0[np.round(uv[ok, 1]).astype(int), np.round(uv[ok, 0]).astype(int)]
                vals.append(fn(In[ok], g.astype(float)))
            errs.append(ANGLES[int(np.argmax(vals))])
    report(name, errs)

def run_levinson(data, gamma, maxrange):
    errs = []
    for k in SETS:
        K, T, grey, P, I, ring = data[k]
        h, w = grey.shape
        Lim = levinson_image(grey, gamma)
        Pe, We = levinson_points(P, ring)
        m = np.linalg.norm(Pe, axis=1) < maxrange
        Pe, We = Pe[m], We[m]
        for ax in range(3):
            vals = []
            for a in ANGLES:
                d = [0, 0, 0]; d[ax] = a
                uv, ok = project(K, T @ rot(*d), Pe, h, w)
                vals.append(np.sum(We[ok] * Lim[np.round(uv[ok, 1]).astype(int), np.round(uv[ok, 0]).astype(int)]))
            errs.append(ANGLES[int(np.argmax(vals))])
    report(f'levinson gamma {gamma} r<{maxrange:g}', errs)

def grid3d(s, n, st):
    import itertools
    K, T, grey, P, I, ring = load(s, n); h, w = grey.shape
    m = np.linalg.norm(P, axis=1) < 25; P = P[m]; I = I[m]
    Tstart = T @ rot(*st)
    pc = P @ Tstart[:3, :3].T + Tstart[:3, 3]; keep = pc[:, 2] > 1; P = P[keep]; In = grey_norm_intensity(I[keep])
    bins = 32
    ib = np.minimum(bins - 1, (In * bins / 256).astype(int))
    def scores(Tc):
        uv, ok = project(K, Tc, P, h, w)
        g = grey[np.round(uv[ok, 1]).astype(int), np.round(uv[ok, 0]).astype(int)].astype(int) * bins // 256
        H = np.zeros((bins, bins)); np.add.at(H, (ib[ok], g), 1); N = ok.sum()
        kxy = (H > 0).sum(); kx = (H.sum(1) > 0).sum(); ky = (H.sum(0) > 0).sum()
        H = cv2.GaussianBlur(H.astype(np.float64), (0, 0), 1.0); p = H / H.sum()
        e = lambda q: -np.sum(q[q > 0] * np.log(q[q > 0]))
        hx, hy, hxy = e(p.sum(1)), e(p.sum(0)), e(p)
        v = hx + hy - hxy - (kxy - kx - ky + 1) / (2 * N)
        return v, 2 * v / (hx + hy), N
    def err(Tc):
        R = Tc[:3, :3] @ T[:3, :3].T
        return np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))
    best = {'mi': (-1, None, 0), 'ecc': (-1, None, 0)}
    for a, b, c in itertools.product(ANGLES, ANGLES, ANGLES):
        Tc = Tstart @ rot(a, b, c)
        v, ecc, N = scores(Tc)
        if v > best['mi'][0]: best['mi'] = (v, Tc, N)
        if ecc > best['ecc'][0]: best['ecc'] = (ecc, Tc, N)
    v0, ecc0, N0 = scores(T)
    print(s, n, st, 'reference: mi %.4f ecc %.4f N %d' % (v0, ecc0, N0))
    for k, (v, Tc, N) in best.items():
        print(' best', k, '%.4f' % v, 'at %.2f deg from the reference' % err(Tc), 'N', N)

if __name__ == '__main__':
    for d in ('pjlab_lidar_camera_calib', 'kitti_object_velodyne_camera'):
        if not os.path.isdir(os.path.join(D, d)):
            print(f'SKIPPED: ../shared/data/{d} not found')
            sys.exit(0)
    if len(sys.argv) > 1 and sys.argv[1] == 'grid3d':
        grid3d(sys.argv[2], sys.argv[3], [float(x) for x in sys.argv[4].split(',')])
        sys.exit(0)
    data = {k: load(*k) for k in SETS}
    print('argmax per (frame, axis): PJLab 1 r p y, PJLab 2 r p y, KITTI 000000 r p y, KITTI 000001 r p y')
    run_mi(data, 'mi32', mi)
    run_mi(data, 'nmi32', nmi)
    run_mi(data, 'mi32 r<40', mi, 40)
    run_mi(data, 'mi32 r<25', mi, 25)
    run_mi(data, 'mi16 r<25', lambda x, y: mi(x, y, 16, 0.5), 25)
    run_mi(data, 'mi64 r<25', lambda x, y: mi(x, y, 64, 1), 25)
    run_mi(data, 'mi32 r<25 inner set 3deg', mi, 25, 0, 3)
    run_mi(data, 'mi32 r<25 inner set 5deg', mi, 25, 0, 5)
    run_mi(data, 'mi32 blur 2px', mi, 1e9, 2)
    for gamma in (0.9, 0.98):
        for maxr in (25, 1e9):
            run_levinson(data, gamma, maxr)
