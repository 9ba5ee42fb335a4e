"""A self-contained 3-D view in the browser: ``view.html`` (:func:`write_view`).

The page animates the robot's collision geometry along the original and the modified trajectory, with the
obstacles (moving ones too) and, per frame, the closest pair of points of each trajectory.  Everything is
inline -- the data as JSON and a small Canvas 2D renderer written for this page (perspective projection,
depth-sorted flat-shaded triangles) -- so the file opens offline with no network fetch.

Controls: the time slider, play / pause, check boxes for either trajectory, drag to orbit, wheel to zoom;
``view.html#t=4.2`` opens at the frame nearest to t = 4.2 s.
Lengths in the page are metres, the world frame of the robot (z up).

The page reports what it drew in ``<pre id="status">`` (``rendered <frames> frames; robot bbox x0 y0 x1 y1;
canvas at x y``: the modified robot's bounding box in canvas pixels and the canvas's place in the page, or
the first error), which the browser test reads.  The page writes nothing to the console.
"""

from __future__ import annotations

import html
import json
import logging
import os
from typing import Any

import fcl
import numpy as np
import trimesh

from ..geometry.obstacles import Scene, as_scene
from ..geometry.queries import distances
from ..geometry.robot import Robot

__all__ = ["write_view", "view_data"]

logger = logging.getLogger(__name__)

#: frames per trajectory in the page (the slider's resolution)
FRAMES = 121
#: at most this many points of a point-cloud obstacle are drawn
MAX_CLOUD_POINTS = 4000
#: at most this many triangles per shape (meshes are simplified to their convex hull beyond it)
MAX_FACES = 400


def _shape_mesh(geom: Any, points: np.ndarray, inflation: float) -> trimesh.Trimesh:
    """A display mesh of an fcl shape (geometry frame): primitives exactly, others by their hull."""
    if isinstance(geom, fcl.Box):
        return trimesh.creation.box(extents=[float(s) for s in geom.side])
    if isinstance(geom, fcl.Sphere):
        return trimesh.creation.icosphere(subdivisions=2, radius=float(geom.radius))
    if isinstance(geom, fcl.Capsule):
        return trimesh.creation.capsule(height=float(geom.lz), radius=float(geom.radius), count=[12, 6])
    if isinstance(geom, fcl.Cylinder):
        return trimesh.creation.cylinder(radius=float(geom.radius), height=float(geom.lz), sections=16)
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if inflation > 0.0:  # points plus a ball: a hull of small spheres around them
        ball = trimesh.creation.icosphere(subdivisions=1, radius=inflation).vertices
        pts = (pts[:, None, :] + ball[None, :, :]).reshape(-1, 3)
    hull = trimesh.convex.convex_hull(pts)
    if len(hull.faces) > MAX_FACES:
        hull = hull.simplify_quadric_decimation(face_count=MAX_FACES) if hasattr(
            hull, "simplify_quadric_decimation") else hull
    return hull


def _pack(mesh: trimesh.Trimesh) -> dict:
    return {"v": np.round(np.asarray(mesh.vertices, float), 5).ravel().tolist(),
            "f": np.asarray(mesh.faces, int).ravel().tolist()}


def _pose_list(H: np.ndarray) -> list[float]:
    return np.round(np.asarray(H, float)[:3, :4], 6).ravel().tolist()


def view_data(robot: Robot, scene: Any, trajectories: dict[str, Any], *, t_span: tuple[float, float] | None = None,
              frames: int = FRAMES, title: str = "splineopt") -> dict:
    """The JSON data of the page: meshes, per-frame element and obstacle poses, closest points.

    Parameters
    ----------
    robot : Robot
    scene : Scene or obstacles
    trajectories : dict of str to Trajectory
        Drawn in order (e.g. ``{"original": a, "modified": b}``); the last one is drawn opaque.
    t_span : (float, float), optional
        The animated times [s] (default: the first trajectory's domain).
    frames : int
        Frames over ``t_span``.
    """
    sc: Scene = as_scene(scene)
    first = next(iter(trajectories.values()))
    t0, t1 = (float(first.times[0]), float(first.times[-1])) if t_span is None else map(float, t_span)
    ts = np.linspace(t0, t1, int(frames))
    elements = [_pack(_shape_mesh(e.geometry, e.points, e.inflation)) for e in robot.elements]
    obstacles = []
    for name, ob in zip(sc.names, sc.obstacles):
        entry: dict[str, Any] = {"name": name}
        if ob.cloud is not None:
            pts = ob.cloud.points
            if len(pts) > MAX_CLOUD_POINTS:
                pts = pts[np.random.default_rng(0).choice(len(pts), MAX_CLOUD_POINTS, replace=False)]
            entry["points"] = np.round(pts, 4).ravel().tolist()
        else:
            entry["meshes"] = [_pack(_shape_mesh(g, ob.piece_points[k], ob.piece_inflations[k]))
                               for k, g in enumerate(ob.pieces)]
        entry["poses"] = [_pose_list(ob.pose(t)) for t in (ts if ob.moving else ts[:1])]
        obstacles.append(entry)
    runs = []
    for label, traj in trajectories.items():
        qs = traj(np.clip(ts, float(traj.times[0]), float(traj.times[-1])))
        poses, closest = [], []
        for q, t in zip(qs, ts):
            robot.place(np.asarray(q, float))
            poses.append([_pose_list(np.asarray(robot.element_pose(k).homogeneous))
                          for k in range(len(robot.elements))])
            if len(sc):
                best = min(distances(robot, sc, q, t=float(t)), key=lambda p: p.distance)
                closest.append(np.round(np.r_[best.point_robot, best.point_obstacle, best.distance], 5).tolist())
        runs.append({"label": label, "poses": poses, "closest": closest})
    return {"title": title, "times": np.round(ts, 6).tolist(), "elements": elements, "obstacles": obstacles,
            "runs": runs}


def write_view(path: str | os.PathLike, robot: Robot, scene: Any, trajectories: dict[str, Any], *,
               t_span: tuple[float, float] | None = None, frames: int = FRAMES, title: str = "splineopt") -> str:
    """Write the self-contained ``view.html`` to ``path``; return the path.  See :func:`view_data`."""
    data = view_data(robot, scene, trajectories, t_span=t_span, frames=frames, title=title)
    text = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    page = _PAGE.replace("@TITLE@", html.escape(title)).replace("@DATA@", text)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(page)
    logger.info("wrote %s (%.0f kB, %d frames)", os.fspath(path), len(page) / 1e3, len(data["times"]))
    return os.fspath(path)


_PAGE = r"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>@TITLE@</title>
<style>
body{margin:0;font:13px sans-serif;background:#f4f4f2;color:#222}
#bar{padding:6px 10px;display:flex;gap:14px;align-items:center;flex-wrap:wrap}
#t{width:320px} canvas{display:block;background:#ffffff;cursor:grab}
.sw{display:inline-block;width:10px;height:10px;margin-right:3px}
#status{position:absolute;left:-9999px}
</style></head><body>
<div id="bar"><b>@TITLE@</b>
<button id="play">play</button>
<input id="t" type="range" min="0" max="0" value="0"> <span id="tl">t = 0 s</span>
<span id="runs"></span><span id="dist"></span></div>
<canvas id="c" width="800" height="560"></canvas>
<pre id="status">loading</pre>
<script type="application/json" id="data">@DATA@</script>
<script>
"use strict";
(function(){
const status=document.getElementById("status");
window.addEventListener("error",function(e){status.textContent="error: "+e.message;});
const D=JSON.parse(document.getElementById("data").textContent);
const cv=document.getElementById("c"),g=cv.getContext("2d");
const COLORS=[[150,150,150],[40,110,220],[220,120,30],[30,160,90]];
const OBST=[200,70,60];
let yaw=-0.9,pitch=0.45,zoom=1.0,frame=0,playing=false;
const show=D.runs.map(()=>true);
// scene centre and size from every element position of every frame and the obstacles
let lo=[1e9,1e9,1e9],hi=[-1e9,-1e9,-1e9];
function grow(x,y,z){lo=[Math.min(lo[0],x),Math.min(lo[1],y),Math.min(lo[2],z)];
  hi=[Math.max(hi[0],x),Math.max(hi[1],y),Math.max(hi[2],z)];}
D.runs.forEach(r=>r.poses.forEach(f=>f.forEach(p=>grow(p[3],p[7],p[11]))));
D.obstacles.forEach(o=>o.poses.forEach(p=>grow(p[3],p[7],p[11])));
const ctr=[0,1,2].map(i=>0.5*(lo[i]+hi[i]));
const size=Math.max(0.3,Math.hypot(hi[0]-lo[0],hi[1]-lo[1],hi[2]-lo[2]));
function xf(p,v,i){return [p[0]*v[i]+p[1]*v[i+1]+p[2]*v[i+2]+p[3],p[4]*v[i]+p[5]*v[i+1]+p[6]*v[i+2]+p[7],
  p[8]*v[i]+p[9]*v[i+1]+p[10]*v[i+2]+p[11]];}
// camera: f points from the centre towards the viewer, r to the right, u up (u = f x r)
function cam(){const cy=Math.cos(yaw),sy=Math.sin(yaw),cp=Math.cos(pitch),sp=Math.sin(pitch);
  return {f:[cp*cy,cp*sy,sp],r:[-sy,cy,0],u:[-sp*cy,-sp*sy,cp]};}
function proj(C,x){const d=[x[0]-ctr[0],x[1]-ctr[1],x[2]-ctr[2]];
  const a=d[0]*C.r[0]+d[1]*C.r[1]+d[2]*C.r[2],b=d[0]*C.u[0]+d[1]*C.u[1]+d[2]*C.u[2];
  const z=d[0]*C.f[0]+d[1]*C.f[1]+d[2]*C.f[2],dist=2.2*size/zoom,s=0.9*Math.min(cv.width,cv.height)*2.2;
  const w=s/(dist-z);return [cv.width/2+a*w,cv.height/2-b*w,z];}
function tris(mesh,pose,C,col,alpha,out,tag){const v=mesh.v,f=mesh.f,W=[];
  for(let i=0;i<v.length;i+=3)W.push(xf(pose,v,i));const P=W.map(x=>proj(C,x));
  for(let k=0;k<f.length;k+=3){const a=W[f[k]],b=W[f[k+1]],c=W[f[k+2]];
    const u=[b[0]-a[0],b[1]-a[1],b[2]-a[2]],w=[c[0]-a[0],c[1]-a[1],c[2]-a[2]];
    const n=[u[1]*w[2]-u[2]*w[1],u[2]*w[0]-u[0]*w[2],u[0]*w[1]-u[1]*w[0]];const nn=Math.hypot(n[0],n[1],n[2])||1;
    const lit=0.35+0.65*Math.abs((n[0]*0.3+n[1]*0.4+n[2]*0.87)/nn);
    out.push({p:[P[f[k]],P[f[k+1]],P[f[k+2]]],z:(P[f[k]][2]+P[f[k+1]][2]+P[f[k+2]][2])/3,
      c:"rgba("+col.map(x=>Math.round(x*lit)).join(",")+","+alpha+")",tag:tag});}}
function draw(){const C=cam(),T=[];g.fillStyle="#ffffff";g.fillRect(0,0,cv.width,cv.height);
  // ground grid through the lowest point
  g.strokeStyle="#e3e3e3";g.lineWidth=1;const gz=lo[2],n=10,st=size/n;
  for(let i=-n;i<=n;i++){const a=proj(C,[ctr[0]+i*st,ctr[1]-n*st,gz]),b=proj(C,[ctr[0]+i*st,ctr[1]+n*st,gz]);
    const c=proj(C,[ctr[0]-n*st,ctr[1]+i*st,gz]),d=proj(C,[ctr[0]+n*st,ctr[1]+i*st,gz]);
    g.beginPath();g.moveTo(a[0],a[1]);g.lineTo(b[0],b[1]);g.moveTo(c[0],c[1]);g.lineTo(d[0],d[1]);g.stroke();}
  D.obstacles.forEach(o=>{const pose=o.poses[Math.min(frame,o.poses.length-1)];
    if(o.meshes)o.meshes.forEach(m=>tris(m,pose,C,OBST,0.55,T,-1));});
  const last=D.runs.length-1;
  D.runs.forEach((r,ri)=>{if(!show[ri])return;const col=COLORS[ri===last?1:(ri===0?0:2+ri%2)];
    r.poses[frame].forEach((pose,e)=>tris(D.elements[e],pose,C,col,ri===last?1.0:0.35,T,ri));});
  T.sort((a,b)=>a.z-b.z);let bb=[1e9,1e9,-1e9,-1e9];
  T.forEach(t=>{g.fillStyle=t.c;g.beginPath();g.moveTo(t.p[0][0],t.p[0][1]);g.lineTo(t.p[1][0],t.p[1][1]);
    g.lineTo(t.p[2][0],t.p[2][1]);g.closePath();g.fill();
    if(t.tag===last)t.p.forEach(q=>{bb=[Math.min(bb[0],q[0]),Math.min(bb[1],q[1]),Math.max(bb[2],q[0]),
      Math.max(bb[3],q[1])];});});
  D.obstacles.forEach(o=>{if(!o.points)return;const pose=o.poses[Math.min(frame,o.poses.length-1)];
    g.fillStyle="rgba(200,70,60,0.8)";for(let i=0;i<o.points.length;i+=3){const q=proj(C,xf(pose,o.points,i));
      g.fillRect(q[0]-1,q[1]-1,2,2);}});
  let txt=[];D.runs.forEach((r,ri)=>{if(!show[ri]||!r.closest.length)return;const c=r.closest[frame];
    const a=proj(C,[c[0],c[1],c[2]]),b=proj(C,[c[3],c[4],c[5]]);
    g.strokeStyle=c[6]>0?"#111":"#e00";g.lineWidth=2;g.beginPath();g.moveTo(a[0],a[1]);g.lineTo(b[0],b[1]);g.stroke();
    [a,b].forEach(q=>{g.fillStyle="#111";g.beginPath();g.arc(q[0],q[1],3,0,6.2832);g.fill();});
    txt.push(r.label+": "+(1000*c[6]).toFixed(1)+" mm");});
  document.getElementById("dist").textContent=txt.length?"closest: "+txt.join(", "):"";
  document.getElementById("tl").textContent="t = "+D.times[frame].toFixed(3)+" s";
  const rc=cv.getBoundingClientRect();
  status.textContent="rendered "+D.times.length+" frames; robot bbox "+bb.map(x=>Math.round(x)).join(" ")+
    "; canvas at "+Math.round(rc.left)+" "+Math.round(rc.top);}
const sl=document.getElementById("t");sl.max=D.times.length-1;
const hm=location.hash.match(/t=([-0-9.eE]+)/);  // view.html#t=4.2 opens at that time [s]
if(hm){let best=0;D.times.forEach((x,i)=>{if(Math.abs(x-hm[1])<Math.abs(D.times[best]-hm[1]))best=i;});
  frame=best;sl.value=frame;}
sl.addEventListener("input",()=>{frame=+sl.value;draw();});
const runs=document.getElementById("runs");
D.runs.forEach((r,ri)=>{const l=document.createElement("label"),b=document.createElement("input");
  b.type="checkbox";b.checked=true;b.addEventListener("change",()=>{show[ri]=b.checked;draw();});
  const col=COLORS[ri===D.runs.length-1?1:(ri===0?0:2+ri%2)],s=document.createElement("span");
  s.className="sw";s.style.background="rgb("+col.join(",")+")";l.append(b,s,r.label);runs.append(l);});
document.getElementById("play").addEventListener("click",function(){playing=!playing;
  this.textContent=playing?"pause":"play";});
setInterval(()=>{if(!playing)return;frame=(frame+1)%D.times.length;sl.value=frame;draw();},50);
let drag=null;cv.addEventListener("mousedown",e=>{drag=[e.clientX,e.clientY];});
window.addEventListener("mouseup",()=>{drag=null;});
window.addEventListener("mousemove",e=>{if(!drag)return;yaw-=0.01*(e.clientX-drag[0]);
  pitch=Math.max(-1.5,Math.min(1.5,pitch+0.01*(e.clientY-drag[1])));drag=[e.clientX,e.clientY];draw();});
cv.addEventListener("wheel",e=>{e.preventDefault();zoom*=Math.exp(-0.001*e.deltaY);draw();},{passive:false});
draw();
})();
</script></body></html>
"""
